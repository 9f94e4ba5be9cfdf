"""Each parameter's ROS description is its own comment (auv_msgs_py.param_docs): a comment-only line at a
field's indentation right above it must be a ``#:`` line. A plain ``#`` line there continues the comment
of the field before it, and the descriptor then tells a user of one parameter what another does (it did
for seven). Lines aligned under a trailing comment are its continuation, as meant."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOURCES = sorted([*ROOT.glob("src/auv_core/*.py"), *ROOT.glob("auv_*/auv_*/*.py")])


def test_a_comment_line_above_a_dataclass_field_documents_that_field():
    wrong = []
    for path in SOURCES:
        lines = path.read_text().splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if not (isinstance(node, ast.ClassDef) and any(
                    "dataclass" in ast.unparse(d) for d in node.decorator_list)):
                continue
            for stmt in node.body:
                if not isinstance(stmt, ast.AnnAssign):
                    continue
                field = lines[stmt.lineno - 1]
                above = lines[stmt.lineno - 2]
                indent = " " * (len(field) - len(field.lstrip()))
                if above.startswith(indent + "#") and not above.startswith(indent + "#:"):
                    wrong.append(f"{path.relative_to(ROOT)}:{stmt.lineno - 1}: {above.strip()[:60]}")
    assert not wrong, "plain comment lines above fields (use '#:'):\n" + "\n".join(wrong)
