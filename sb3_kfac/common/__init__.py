"""SB3-aware pieces shared by the algorithms: Fisher losses for SB3 policies."""
