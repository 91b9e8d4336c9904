"""Follow Path retime written on the curve's Evaluation Time (on request: it moves every rider of the curve).

The curve's eval_time F-curve is recorded once on the Curve data (keys, mute, its modifiers' mute, the value,
whether the F-curve and the action existed), its modifiers muted (Animate Path's Generator would override keys)
and the new keys written; restore_eval_time puts all of it back.
"""

from __future__ import annotations

import bpy

from .. import compat, keys
from . import follow as path_follow

RECIPE_CURVE = "keyanim_eval_time"


def riders(curve: bpy.types.Curve) -> list[bpy.types.Object]:
    """Objects with an active Follow Path on an object using this curve (all of them move with its eval_time)."""
    return [obj for obj in bpy.data.objects for con in obj.constraints
            if con.type == "FOLLOW_PATH" and not con.mute and con.target is not None and con.target.data == curve]


def check(obj: bpy.types.Object, con: bpy.types.Constraint, offset_path: str) -> bpy.types.Curve:
    """The curve whose Evaluation Time may take this rider's retime; ValueError why not."""
    if con.use_fixed_location:
        raise ValueError(f"Follow Path {con.name!r} uses Fixed Position: the curve's Evaluation Time does not move "
                         "this rider (retime its Offset Factor instead)")
    curve = con.target.data
    if path_follow.driver(curve, "eval_time") is not None:
        raise ValueError(f"the Evaluation Time of {curve.name!r} is driven: the driver would override new keys")
    offset = compat.find_fcurve(obj, offset_path, 0)
    if path_follow.driver(obj, offset_path) is not None or (
            offset is not None and not offset.mute and (len(offset.keyframe_points) or len(offset.modifiers))):
        raise ValueError(f"Follow Path {con.name!r}: its Offset is animated, so Evaluation Time alone cannot carry "
                         "this rider's timing (retime the rider instead)")
    return curve


def write_eval_time(curve: bpy.types.Curve, data: keys.KeyData) -> None:
    """Record the curve's eval_time animation once, mute its F-modifiers and write `data` as its keys."""
    fcurve = compat.find_fcurve(curve, "eval_time", 0)
    if curve.get(RECIPE_CURVE) is None:
        record = {"had_anim": curve.animation_data is not None,
                  "had_action": curve.animation_data is not None and curve.animation_data.action is not None,
                  "had_fcurve": fcurve is not None, "eval_time": float(curve.eval_time)}
        if fcurve is not None:
            record.update(keys=keys.read_keys(fcurve).to_dict(), mute=fcurve.mute,
                          modifiers=[m.mute for m in fcurve.modifiers])
        curve[RECIPE_CURVE] = record
    if fcurve is None:
        fcurve = compat.ensure_fcurve(curve, "eval_time", 0)
    fcurve.mute = False
    for modifier in fcurve.modifiers:
        modifier.mute = True
    keys.write_keys(fcurve, data)


def restore_eval_time(curve: bpy.types.Curve) -> bool:
    """Undo write_eval_time exactly; False if the curve holds no record."""
    record = curve.get(RECIPE_CURVE)
    if record is None:
        return False
    record = record.to_dict()       # a plain copy: the IDProperty is freed by the del below
    fcurve = compat.find_fcurve(curve, "eval_time", 0)
    if fcurve is not None:
        if record["had_fcurve"]:
            keys.write_keys(fcurve, keys.KeyData.from_dict(record["keys"]))
            fcurve.mute = bool(record["mute"])
            for modifier, mute in zip(fcurve.modifiers, record["modifiers"]):
                modifier.mute = bool(mute)
        else:
            compat.remove_fcurve(curve, fcurve)
    del curve[RECIPE_CURVE]
    anim = curve.animation_data
    if anim is not None and not record["had_action"] and anim.action is not None and not len(compat.fcurves(curve)):
        action = anim.action
        anim.action = None
        if action.users == 0:
            bpy.data.actions.remove(action)
    if not record["had_anim"] and anim is not None and not len(anim.drivers):
        curve.animation_data_clear()
    curve.eval_time = float(record["eval_time"])
    return True
