"""Copies in the docs that must not drift from their one source."""
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wiring_table_matches_pins_h():
    pins = (REPO / "firmware/avr/pins.h").read_text()
    rows = re.findall(r"//\s+(M\d)\s+index \d\s+(OC\dA)\s+(P[A-L]\d)\s+Arduino (D\d+)\s+(P[A-L]\d)\s+Arduino (D\d+)\s+(P[A-L]\d)\s+Arduino (D\d+)", pins)
    assert len(rows) == 4
    doc = (REPO / "docs/real-wrist.md").read_text()
    for motor, oc, step_port, step_d, dir_port, dir_d, en_port, en_d in rows:
        line = next(l for l in doc.splitlines() if l.startswith(f"| {motor} "))
        cells = [c.strip() for c in line.split("|")]
        assert cells[3].startswith(f"{step_d} ({step_port}, {oc}"), line
        assert cells[4] == f"{dir_d} ({dir_port})" and cells[5] == f"{en_d} ({en_port})", line


def test_readme_links_the_real_wrist_page():
    assert "docs/real-wrist.md" in (REPO / "README.md").read_text()
