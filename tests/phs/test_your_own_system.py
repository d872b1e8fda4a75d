"""docs/phs_your_own_system.md: the whole program of §3 (PDE on paper -> converging simulation)
has fewer than 40 lines of user code and runs as written (its own asserts: the energy balance
every step and the observed order)."""
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _program() -> str:
    text = (ROOT / "docs" / "phs_your_own_system.md").read_text(encoding="utf-8")
    section = text.split("## 3.", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_program_is_short_and_runs():
    code = _program()
    lines = [l for l in code.splitlines() if l.strip() and not l.strip().startswith("#")]
    assert len(lines) < 40, len(lines)
    ns: dict = {}
    exec(compile(code, "phs_your_own_system.md", "exec"), ns)
    assert ns["study"].observed_order > 0.6
