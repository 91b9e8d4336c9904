"""A recording stand-in for `bpy.types.UILayout`, so that tests can draw panels and menus headlessly.

Drawing fails as Blender would: every drawn property must exist in its data's RNA (or as the ID property
a '["name"]' path names), every operator, menu and UI list must be registered, and every property set on an
operator button must exist in the operator's RNA. What is drawn is kept, in order, in `Layout.drawn`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import bpy


@dataclass
class Drawn:
    """One call on a layout, e.g. `prop`, `label`, `operator` or `grid_flow`, and what it drew."""

    kind: str
    args: tuple = ()                                   # the positional arguments, as passed
    kwargs: dict = field(default_factory=dict)         # the keyword arguments, as passed
    name: str = ""                                     # the property, operator, menu or UI list's property
    text: str | None = None
    icon: str | None = None
    props: dict = field(default_factory=dict)          # an operator button's properties, in the order set
    enabled: bool = True                               # the layout's state when it was drawn
    active: bool = True
    alert: bool = False


def check_property(data: Any, name: str) -> None:
    """Fail unless `data` has the property `name` (an RNA property, or the ID property of '["key"]')."""
    if name.startswith('["') and name.endswith('"]'):
        assert name[2:-2] in data, f"{data!r} has no ID property {name}"
        return
    rna = data.bl_rna
    assert name in rna.properties, f"{name} is not a property of {rna.identifier}"


def operator_rna(idname: str) -> bpy.types.Struct:
    """The RNA of the registered operator `idname` ("keyanim.apply_kinegraph"); fails when there is none."""
    category, name = idname.split(".")
    try:
        return getattr(getattr(bpy.ops, category), name).get_rna_type()
    except KeyError:
        raise AssertionError(f"no operator {idname}") from None


class OperatorButton:
    """What `Layout.operator` returns: setting a property the operator lacks fails; values read back as set."""

    def __init__(self, idname: str, rna: bpy.types.Struct, props: dict) -> None:
        object.__setattr__(self, "_idname", idname)
        object.__setattr__(self, "_rna", rna)
        object.__setattr__(self, "_props", props)

    def __setattr__(self, key: str, value: Any) -> None:
        assert key in self._rna.properties, f"{self._idname} has no property {key}"
        self._props[key] = value

    def __getattr__(self, key: str) -> Any:
        if key.startswith("_"):
            raise AttributeError(key)
        if key in self._props:
            return self._props[key]
        assert key in self._rna.properties, f"{self._idname} has no property {key}"
        prop = self._rna.properties[key]
        return prop.default_array if getattr(prop, "is_array", False) else getattr(prop, "default", None)


def _sub_layout(kind: str) -> Callable[..., Layout]:
    """A Layout method that records the call `kind` (row, column, box, ...) and returns the new sub-layout."""
    def method(self: Layout, *args, **kwargs) -> Layout:
        return self._sub(kind, args, kwargs)
    method.__name__ = kind
    return method


class Layout:
    """Stands in for a UILayout. Sub-layouts (row, column, box, ...) share their parent's `drawn` record."""

    def __init__(self, parent: Layout | None = None) -> None:
        self.drawn: list[Drawn] = parent.drawn if parent is not None else []
        self._parent = parent
        self.enabled = self.active = True
        self.alert = self.use_property_split = False
        self.use_property_decorate = True
        self.scale_x = self.scale_y = 1.0
        self.alignment = "EXPAND"
        self.operator_context = "INVOKE_DEFAULT"

    def _state(self, name: str) -> bool:
        """`enabled`, `active` or `alert` as it shows: a disabled parent disables, an alerting one alerts."""
        value = getattr(self, name)
        if self._parent is None:
            return value
        inherited = self._parent._state(name)
        return (value or inherited) if name == "alert" else (value and inherited)

    def _add(self, kind: str, args: tuple, kwargs: dict, name: str = "") -> Drawn:
        item = Drawn(kind, args, dict(kwargs), name, kwargs.get("text"), kwargs.get("icon"),
                     enabled=self._state("enabled"), active=self._state("active"), alert=self._state("alert"))
        self.drawn.append(item)
        return item

    # --- sub-layouts: recorded (tests check e.g. grid_flow's row_major and columns), drawn into by the caller
    def _sub(self, kind: str, args: tuple, kwargs: dict) -> Layout:
        self._add(kind, args, kwargs)
        return Layout(self)

    row = _sub_layout("row")
    column = _sub_layout("column")
    box = _sub_layout("box")
    split = _sub_layout("split")
    grid_flow = _sub_layout("grid_flow")
    column_flow = _sub_layout("column_flow")

    # --- items
    def label(self, *args, **kwargs) -> None:
        item = self._add("label", args, kwargs)
        item.text = args[0] if args else kwargs.get("text", "")

    def separator(self, *args, **kwargs) -> None:
        self._add("separator", args, kwargs)

    def prop(self, data: Any, property: str, *args, **kwargs) -> None:
        check_property(data, property)
        self._add("prop", (data, property, *args), kwargs, property)

    def prop_search(self, data: Any, property: str, search_data: Any, search_property: str, *args, **kwargs) -> None:
        check_property(data, property)
        check_property(search_data, search_property)
        self._add("prop_search", (data, property, search_data, search_property, *args), kwargs, property)

    def operator(self, operator: str, *args, **kwargs) -> OperatorButton:
        rna = operator_rna(operator)
        item = self._add("operator", (operator, *args), kwargs, operator)
        return OperatorButton(operator, rna, item.props)

    def operator_menu_enum(self, operator: str, property: str, *args, **kwargs) -> None:
        rna = operator_rna(operator)
        assert property in rna.properties, f"{operator} has no property {property}"
        assert rna.properties[property].type == "ENUM", f"{operator}.{property} is not an enum"
        self._add("operator_menu_enum", (operator, property, *args), kwargs, operator)

    def menu(self, menu: str, *args, **kwargs) -> None:
        assert hasattr(bpy.types, menu), f"no menu {menu}"
        self._add("menu", (menu, *args), kwargs, menu)

    def template_icon(self, *args, **kwargs) -> None:
        self._add("template_icon", args, kwargs)

    def template_curve_mapping(self, data: Any, property: str, *args, **kwargs) -> None:
        check_property(data, property)
        self._add("template_curve_mapping", (data, property, *args), kwargs, property)

    def template_list(self, listtype_name: str, list_id: str, dataptr: Any, propname: str, active_dataptr: Any,
                      active_propname: str, *args, **kwargs) -> None:
        assert hasattr(bpy.types, listtype_name), f"no UI list {listtype_name}"
        check_property(dataptr, propname)
        check_property(active_dataptr, active_propname)
        self._add("template_list", (listtype_name, list_id, dataptr, propname, active_dataptr, active_propname,
                                    *args), kwargs, propname)

    # --- reading the record
    def of(self, *kinds: str) -> list[Drawn]:
        """What was drawn by these calls (all calls without `kinds`), in order."""
        return [item for item in self.drawn if not kinds or item.kind in kinds]

    def names(self, *kinds: str) -> list[str]:
        """The properties, operators and menus drawn by these calls (all calls without `kinds`), in order."""
        return [item.name for item in self.of(*kinds) if item.name]

    def labels(self) -> list[str]:
        """The labels' texts, in order."""
        return [item.text for item in self.of("label")]

    def buttons(self, idname: str = "") -> list[Drawn]:
        """The operator buttons drawn (only those of `idname` when given), in order."""
        return [item for item in self.of("operator") if not idname or item.name == idname]
