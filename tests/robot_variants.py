"""Robots no bundled file names: an MJCF at another size, mass and servo stiffness, written by the
tests that walk them (``test_robot_variants``) or refuse their steps (``test_bad_input_properties``).

Similarity scaling by three factors, S for length, M for mass, K for stiffness: lengths (body, geom,
site and inertial positions, geom sizes and ``fromto``, the home keyframe's base position) by S,
masses by M S^3 and inertias by M S^5 (the same density), and the torque it takes to hold a
configuration against gravity by M S^4, so position servos' ``forcerange`` scale by M S^4 and their
``kp`` and ``kv`` by K M S^4: with K = 1 every joint is as stiff relative to its load as before, with
K = 1/500 it is 500 times softer. Joint armature and damping are left as they are.
"""

from __future__ import annotations

import random
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco

_LENGTHS = ("pos", "fromto", "size")
_PLACED = ("body", "geom", "site", "inertial")
# the ranges the issue names: size x0.7-1.2, mass x0.7-1.4, servo kp and kv down to 1/500
SCALE_RANGE = (0.7, 1.2)
MASS_RANGE = (0.7, 1.4)
STIFFNESS_RANGE = (1.0 / 500.0, 1.0)


@dataclass(frozen=True)
class Variant:
    """The three factors of a variant."""

    scale: float = 1.0
    mass: float = 1.0
    stiffness: float = 1.0

    @classmethod
    def drawn(cls, seed: int) -> Variant:
        """Factors drawn uniformly (the stiffness log-uniformly) from the issue's ranges."""
        r = random.Random(seed)
        lo, hi = STIFFNESS_RANGE
        return cls(
            round(r.uniform(*SCALE_RANGE), 3),
            round(r.uniform(*MASS_RANGE), 3),
            round(lo * (hi / lo) ** r.random(), 5),
        )

    def __str__(self) -> str:
        return f"size x{self.scale:g}, mass x{self.mass:g}, stiffness x{self.stiffness:g}"


def _scaled(text: str, factor: float) -> str:
    return " ".join(repr(float(v) * factor) for v in text.split())


def write_variant(source: Path, out: Path, variant: Variant) -> Path:
    """``source`` (a robot MJCF) as ``variant``, written to ``out`` (a file path); returns it."""
    s, m, k = variant.scale, variant.mass, variant.stiffness
    tree = ET.parse(source)
    for element in tree.getroot().iter():
        tag = element.tag
        if tag in _PLACED and not (tag == "geom" and element.get("type") == "plane"):
            for attr in _LENGTHS:
                if attr in element.attrib:
                    element.set(attr, _scaled(element.get(attr), s))
        if tag in ("inertial", "geom") and "mass" in element.attrib:
            element.set("mass", _scaled(element.get("mass"), m * s**3))
        if tag == "inertial":
            for attr in ("diaginertia", "fullinertia"):
                if attr in element.attrib:
                    element.set(attr, _scaled(element.get(attr), m * s**5))
        if tag == "position":
            for attr in ("kp", "kv"):
                if attr in element.attrib:
                    element.set(attr, _scaled(element.get(attr), k * m * s**4))
        if tag in ("position", "motor", "general") and "forcerange" in element.attrib:
            element.set("forcerange", _scaled(element.get("forcerange"), m * s**4))
        if tag == "key" and element.get("qpos"):
            q = element.get("qpos").split()
            q[:3] = [repr(float(v) * s) for v in q[:3]]
            element.set("qpos", " ".join(q))
    out.parent.mkdir(parents=True, exist_ok=True)
    tree.write(out)
    return out


def write_motor_variant(source: Path, out: Path) -> Path:
    """``source`` with every position servo a torque motor of the servo's force range (gear 1,
    read from the compiled model, defaults resolved), the keyframes' servo references dropped
    and walker's drive hint (``<custom><text name="walker.drive">``) removed: a robot whose
    actuators are motors, driven as the model has them."""
    compiled = mujoco.MjModel.from_xml_path(str(source))
    tree = ET.parse(source)
    root = tree.getroot()
    for actuators in root.iter("actuator"):
        for servo in [e for e in actuators if e.tag == "position"]:
            index = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_ACTUATOR, servo.get("name"))
            lo, hi = compiled.actuator_forcerange[index]
            motor = ET.SubElement(actuators, "motor", name=servo.get("name"))
            motor.set("joint", servo.get("joint"))
            motor.set("ctrlrange", f"{float(lo)!r} {float(hi)!r}")
            actuators.remove(servo)
    for key in root.iter("key"):
        key.attrib.pop("ctrl", None)
    for custom in root.iter("custom"):
        for text in [e for e in custom if e.get("name", "").startswith("walker.")]:
            custom.remove(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    tree.write(out)
    return out
