"""Checks shared by the command-line tests (not collected: no ``test_`` prefix)."""


def one_error_line(err: str, *names: str) -> str:
    """The single ``teleobs: error: …`` line of ``err``, which must name each of ``names``."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("teleobs: error: "), err
    for name in names:
        assert name in lines[0], (name, lines[0])
    assert "Traceback" not in err
    return lines[0]
