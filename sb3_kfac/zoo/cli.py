"""``sb3-kfac train|enjoy ...`` and ``python -m sb3_kfac.zoo train|enjoy ...``: rl-zoo3's own commands."""

from __future__ import annotations

import argparse
import difflib
import sys
from collections.abc import Callable, Sequence
from unittest import mock

import rl_zoo3.train
from rl_zoo3.enjoy import enjoy
from rl_zoo3.train import train
from rl_zoo3.utils import ALGOS

from sb3_kfac.zoo.exp_manager import KFACExperimentManager
from sb3_kfac.zoo.registration import ALGORITHMS, register

VERBS: dict[str, Callable[[], None]] = {
    "train": train,
    "enjoy": enjoy,
}
DEFAULT_ALGO = "ppokfac"
USAGE = (
    "usage: sb3-kfac {train,enjoy} [rl-zoo3 options]\n"
    "  rl-zoo3's commands, with ppokfac, acktr and pposgd registered and their hyperparameters packaged.\n"
    f"  --algo defaults to {DEFAULT_ALGO}; `enjoy` reads the `logs` folder that `train` writes unless -f is given.\n"
    "  `sb3-kfac train --help` lists every option."
)


def main(argv: Sequence[str] | None = None) -> None:
    """Run one of rl-zoo3's commands with our algorithms registered.

    :param argv: the arguments after the program name (default: ``sys.argv[1:]``)
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("-h", "--help"):
        print(USAGE)
        return
    if not args or args[0] not in VERBS:
        problem = "a command is needed" if not args else f"unknown command {args[0]!r}"
        print(f"sb3-kfac: {problem}; allowed: {sorted(VERBS)}\n{USAGE}", file=sys.stderr)
        raise SystemExit(2)
    verb, rest = args[0], args[1:]
    register()
    rest = _with_defaults(verb, rest)
    with (
        mock.patch.object(sys, "argv", [f"sb3-kfac {verb}", *rest]),
        mock.patch.object(rl_zoo3.train, "ExperimentManager", KFACExperimentManager),
    ):
        VERBS[verb]()


def _with_defaults(verb: str, args: list[str]) -> list[str]:
    parser = argparse.ArgumentParser(prog=f"sb3-kfac {verb}", add_help=False)
    parser.add_argument("--algo")
    parser.add_argument("-f", "--folder", "--log-folder")
    known, _ = parser.parse_known_args(args)
    algo = known.algo or DEFAULT_ALGO
    if algo not in ALGOS:
        close = difflib.get_close_matches(algo, ALGOS, n=3)
        hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
        parser.error(f"argument --algo: invalid choice {algo!r}; {hint}allowed: {sorted(ALGOS)}")
    defaults = [] if known.algo else ["--algo", DEFAULT_ALGO]
    if verb == "enjoy" and known.folder is None and algo in ALGORITHMS:
        # rl-zoo3's default folder holds its pretrained agents (and triggers a Hub download); ours are in `logs`
        defaults += ["--folder", "logs"]
    return [*defaults, *args]
