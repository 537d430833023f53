"""docs/reliability.md is the table of the fault tests' markers (tests/reliability_page.py)."""

from pathlib import Path

import pytest

from tests import reliability_page


def test_the_reliability_page_is_generated_from_the_fault_tests():
    found = reliability_page.faults()
    assert {f.family for f in found} == set(reliability_page.FAMILIES), "every family has tests"
    assert reliability_page.PAGE.read_text() == reliability_page.page(found), (
        "docs/reliability.md is out of date with the tests' fault markers: run `python tests/reliability_page.py`"
    )


def test_a_fault_marker_needs_a_known_family(tmp_path: Path):
    (tmp_path / "test_x.py").write_text(
        "import pytest\n\n@pytest.mark.fault(family='other', fault='f', outcome='o')\ndef test_x():\n    pass\n"
    )
    with pytest.raises(ValueError, match="fault family must be one of"):
        reliability_page.faults(tmp_path)
