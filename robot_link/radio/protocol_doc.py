"""Write docs/protocol.md from the radio tables: ``python -m robot_link.radio.protocol_doc``."""

from __future__ import annotations

import sys
from pathlib import Path

from ._payloads import protocol_markdown

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"

if __name__ == "__main__":
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else DOC
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(protocol_markdown() + "\n")
    print(f"wrote {out}")
