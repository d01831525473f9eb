"""docs/profiles.md holds the per-channel write/read table generated from the code."""

from __future__ import annotations

from pathlib import Path

from terrainctl.channels import CHANNELS
from terrainctl.io.ros_write import written_as

DOC = Path(__file__).resolve().parents[2] / "docs" / "profiles.md"
START, END = "<!-- channel-table:start -->", "<!-- channel-table:end -->"


def channel_table() -> str:
    rows = ["| channel | SI unit | kind | description | topic | type | field |",
            "|---|---|---|---|---|---|---|"]
    for ch, unit, topic, msgtype, fld in written_as():
        spec = CHANNELS[ch]
        rows.append(f"| `{ch}` | {unit or '-'} | {spec.kind} | {spec.description} | `{topic}` | "
                    f"{msgtype} | `{fld}` |")
    return "\n".join(rows)


def _render(text: str) -> str:
    a, b = text.index(START) + len(START), text.index(END)
    return text[:a] + "\n" + channel_table() + "\n" + text[b:]


def test_channel_table_is_current():
    text = DOC.read_text(encoding="utf-8")
    assert _render(text) == text, "run: python tests/io/test_docs.py"
    assert len(written_as()) == len(CHANNELS)


if __name__ == "__main__":
    DOC.write_text(_render(DOC.read_text(encoding="utf-8")), encoding="utf-8")
