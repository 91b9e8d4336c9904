"""Node sockets are addressed by name or identifier through blender.compat.socket, never by position.

Blender 5.2 gave the Compare node only the sockets of its data type and Boolean Math NOT one input, so
`inputs[4]` broke every Barr deformer there. The builder modules may use `.inputs` / `.outputs` only to
test membership (`"Type" in node.inputs`) or to iterate; every other module of keyanim_addon/blender may
not subscript them with a number or an arithmetic expression, nor pair them with values by `zip`.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BLENDER = ROOT / "keyanim_addon" / "blender"
#: the modules that build node groups: all their socket access goes through compat.socket
BUILDERS = ("nodetree.py", "deform/barr.py", "deform/ffd.py", "dynamics/squash_nodes.py", "morph/nodes.py",
            "morph/field.py")
SOCKETS = {"inputs", "outputs"}


def _parents(tree: ast.AST) -> dict[ast.AST, ast.AST]:
    return {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}


def _allowed_in_builder(node: ast.Attribute, parents: dict) -> bool:
    """`x in node.inputs` and iterating over the sockets (for, comprehension) address no socket."""
    parent = parents.get(node)
    if isinstance(parent, ast.Compare):
        return node in parent.comparators and all(isinstance(op, (ast.In, ast.NotIn)) for op in parent.ops)
    if isinstance(parent, ast.comprehension) or isinstance(parent, ast.For):
        return parent.iter is node
    return False


def _positional(node: ast.Subscript) -> bool:
    """`inputs[2]`, `inputs[-1]`, `inputs[index + 1]`: a number or arithmetic as the key."""
    key = node.slice
    if isinstance(key, ast.Constant):
        return isinstance(key.value, int)
    return isinstance(key, (ast.BinOp, ast.UnaryOp, ast.Slice))


def violations(source: str, builder: bool) -> list[str]:
    """Line numbers and text of the socket accesses `source` may not make."""
    tree = ast.parse(source)
    parents = _parents(tree)
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and node.attr in SOCKETS):
            continue
        parent = parents.get(node)
        if builder:
            bad = not _allowed_in_builder(node, parents)
        else:
            bad = (isinstance(parent, ast.Subscript) and parent.value is node and _positional(parent)) or (
                isinstance(parent, ast.Call) and isinstance(parent.func, ast.Name) and parent.func.id == "zip")
        if bad:
            found.append(f"{node.lineno}: {ast.get_source_segment(source, parent or node)}")
    return found


def _builder_node_calls_with_number_keys(source: str) -> list[str]:
    """`b.node("ShaderNodeMath", {0: a, 1: b})`: a Builder input mapping keyed by position."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr in {"node", "result"}:
            for arg in node.args:
                if isinstance(arg, ast.Dict) and any(isinstance(k, ast.Constant) and isinstance(k.value, int)
                                                     for k in arg.keys):
                    found.append(f"{node.lineno}: {ast.get_source_segment(source, node)[:80]}")
    return found


@pytest.mark.parametrize("path", sorted(p.relative_to(BLENDER).as_posix() for p in BLENDER.rglob("*.py")))
def test_no_socket_is_addressed_by_position(path: str) -> None:
    if path == "compat.py":
        return  # compat.socket itself reads the socket lists
    source = (BLENDER / path).read_text(encoding="utf-8")
    found = violations(source, builder=path in BUILDERS) + _builder_node_calls_with_number_keys(source)
    assert not found, f"keyanim_addon/blender/{path}: sockets by position (use compat.socket):\n" + "\n".join(found)


def test_every_builder_module_exists() -> None:
    missing = [p for p in BUILDERS if not (BLENDER / p).is_file()]
    assert not missing, f"BUILDERS names modules that moved or were removed: {missing}"


def test_the_check_catches_what_broke_on_5_2() -> None:
    """The lines that failed on 5.2, and their by-name replacements."""
    broken = ("b.set(cmp.inputs[4], x)\n"
              "v = node.inputs[index + 1]\n"
              "for s, v in zip(node.inputs, (a, b)):\n    pass\n"
              "out = node.outputs[0]\n")
    assert sorted(int(line.split(":")[0]) for line in violations(broken, builder=False)) == [1, 2, 3, 5]
    assert len(violations('x = node.outputs["Result"]\nxyz = node.outputs', builder=True)) == 2
    assert violations('if "Type" in node.inputs:\n    pass\nany(s.is_linked for s in n.outputs)\n'
                      'y = node.inputs["Image"]', builder=False) == []
    assert violations('ok = "Type" in node.inputs and any(s.is_linked for s in n.outputs)', builder=True) == []
    assert len(_builder_node_calls_with_number_keys('b.node("ShaderNodeMath", {0: a, 1: c})')) == 1
    assert _builder_node_calls_with_number_keys('b.node("ShaderNodeMath", {"Value": a})') == []
