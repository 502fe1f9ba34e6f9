"""URDF variants of an arm + drum robot: other arm length, masses, drum offset, friction.

A variant is built with yourdfpy from a source URDF (default: the shipped ``rassor.urdf``),
validated with :func:`rassor_pin.model.loading.load_model` (source and variant must have the
paper's structure) and returned as URDF text; the source is never modified. yourdfpy keeps
links, joints and materials only: other top-level elements and comments are dropped (the
variant gets its own header comment) and relative mesh file names are made absolute, each
reported in :attr:`Variant.notes`.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yourdfpy
from lxml import etree

from ..exceptions import (
    NonPhysicalParameterError,
    OutputExistsError,
    UrdfError,
    UrdfParseError,
    input_file_problem,
)
from ..params import THETA_NAMES
from .files import read_urdf_file, urdf_path
from .loading import LUNAR_GRAVITY, load_model
from .robot import RobotModel
from .validation import parse_xml
from .variant_edit import (
    Editor,
    add_regolith_link,
    arm_line,
    set_arm_length,
    set_body_mass,
    set_com_offset,
    set_own_mass,
)

REGOLITH_LINK = "regolith"
"""The link (fixed to the drum) that holds the regolith, by default."""
_A2_HINT = (
    "; at a2 = 0 the drum's centre of mass is on its axis and the regolith mass cannot be "
    "identified (p2 = G2 = 0); a negative a2 breaks the q2 = 0 convention (load with "
    "q_offset[1] + π instead)"
)


def _finite(x: Any) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


@dataclass(frozen=True)
class VariantSettings:
    """What a variant changes, in the source's own frames (``None`` keeps the source's value;
    links fixed to the arm or drum, other than the regolith link, keep their places):
    ``arm_length`` a1 [m] > 0 (the drum joint moves along the arm's line; the arm link's centre
    of mass, visuals' and collisions' origins and box sizes along it scale by the same ratio);
    ``arm_mass`` m1, ``drum_mass`` m_ex (without the regolith link) [kg] >= 0 (the link's own
    mass set so that its body weighs that; inertia scaled, centre of mass kept);
    ``regolith_mass`` m_reg [kg] >= 0 (a source without a regolith link gets a point mass on a
    fixed joint ``regolith_joint`` at the drum's centre of mass, or at ``com_offset``);
    ``com_offset`` a2 [m] > 0 (the drum's and regolith's centres of mass that far from the drum
    axis, on the arm's line at q2 = 0, away from the pivot); ``damping`` (f_v1, f_v2)
    [N·m·s/rad] and ``friction`` (f_s1, f_s2) [N·m] >= 0. A bad value:
    NonPhysicalParameterError."""

    arm_length: float | None = None
    arm_mass: float | None = None
    drum_mass: float | None = None
    regolith_mass: float | None = None
    com_offset: float | None = None
    damping: tuple[float, float] | None = None
    friction: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("arm_length", "com_offset", "arm_mass", "drum_mass", "regolith_mass"):
            length = name in ("arm_length", "com_offset")
            value = getattr(self, name)
            if value is None or (_finite(value) and (value > 0 if length else value >= 0)):
                continue
            what = "m must be a finite length > 0" if length else "kg must be a finite mass >= 0"
            hint = _A2_HINT if name == "com_offset" else ""
            raise NonPhysicalParameterError(f"{name} = {value!r} {what}{hint}", name, value)
        for name, unit in (("damping", "N·m·s/rad"), ("friction", "N·m")):
            if (value := getattr(self, name)) is None:
                continue
            pair = tuple(value)
            if len(pair) != 2 or not all(_finite(v) and v >= 0 for v in pair):
                msg = (
                    f"{name} = {value!r} must be two finite numbers >= 0 [{unit}] (arm joint, "
                    "drum joint)"
                )
                raise NonPhysicalParameterError(msg, name, value)
            object.__setattr__(self, name, (float(pair[0]), float(pair[1])))

    def changes(self) -> dict[str, Any]:
        """The settings that are not ``None``."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclass(frozen=True, eq=False)
class Variant:
    """A validated variant: its URDF ``text``, the ``robot`` loaded from it (without geometry),
    the ``settings``, the ``source`` file (``None`` for text) and ``notes`` on what was done
    beyond the settings."""

    text: str
    robot: RobotModel
    settings: VariantSettings
    source: Path | None
    notes: tuple[str, ...] = field(default=())

    @property
    def a2(self) -> float:
        """Drum + regolith centre of mass from the drum axis, a2 = G2 / (g m2) [m]."""
        paper = self.robot.require_paper()
        return float(paper.theta[4] / (self.robot.gravity * paper.m2))


def build_variant(
    source: str | Path | None = None,
    settings: VariantSettings | None = None,
    *,
    source_text: str | None = None,
    gravity: float = LUNAR_GRAVITY,
    q_offset: Sequence[float] | None = None,
    regolith_link: str = REGOLITH_LINK,
    **changes: Any,
) -> Variant:
    """Build and validate a variant of the ``source`` file (or ``source_text``) with
    ``settings``, overridden by keyword ``changes`` (e.g. ``arm_length=0.4``); ``gravity`` and
    ``q_offset`` as for :func:`load_model`. NonPhysicalParameterError: a bad setting, or a mass
    below that of the links fixed to the body; UrdfError: the source, or the variant, does not
    fit the paper's structure."""
    settings = dataclasses.replace(settings or VariantSettings(), **changes)
    notes: list[str] = []
    path = None if source_text is not None else Path(source) if source is not None else urdf_path()
    text = read_urdf_file(path) if path is not None else str(source_text)
    links = _links(text, path, regolith_link)
    base = load_model(path, gravity, q_offset=q_offset, urdf_string=source_text, **links)
    base.require_paper()
    offset = base.q_offset.copy()
    _note_dropped(text, notes)
    try:
        urdf = yourdfpy.URDF.load(
            io.BytesIO(text.encode("utf-8")),
            build_scene_graph=False,
            build_collision_scene_graph=False,
            load_meshes=False,
            load_collision_meshes=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
    except Exception as exc:  # yourdfpy raises many kinds
        raise UrdfParseError(f"yourdfpy could not read it ({exc})", path) from exc
    ed = Editor(urdf, path, notes)
    _apply_settings(ed, base, settings, regolith_link, offset)
    if source_text is None and path is not None:
        _absolute_meshes(ed, path.parent)
    if not settings.changes():
        notes.append("no changes requested: the variant is a normalized copy of the source")
    plain = _to_text(urdf, "")
    links = _links(plain, None, regolith_link)
    robot = load_model(urdf_string=plain, gravity=gravity, q_offset=tuple(offset), **links)
    # The header is an XML comment: the model it describes is the one just validated.
    final = _to_text(urdf, _header(path, settings, robot, offset))
    robot = dataclasses.replace(robot, urdf_text=final)
    return Variant(final, robot, settings, path, tuple(notes))


def _links(text: str, path: Path | None, regolith_link: str) -> dict[str, Any]:
    """load_model's keywords: no geometry; the regolith link as payload if the URDF has it."""
    links = parse_xml(text, path).findall("link")
    has = any(lk.get("name") == regolith_link for lk in links)
    return {"payload_links": (regolith_link,) if has else (), "with_geometry": False}


def _apply_settings(
    ed: Editor, base: RobotModel, settings: VariantSettings, regolith_link: str, offset: np.ndarray
) -> None:
    arm_joint, drum_joint = (ed.joint(n) for n in base.joint_names)
    arm, drum = arm_joint.child, drum_joint.child
    has_regolith = base.require_paper().regolith_link is not None
    reg_joint = ed.joint_of_child(regolith_link) if has_regolith else None
    line = arm_line(arm_joint, drum_joint, offset)
    if settings.arm_length is not None:
        set_arm_length(ed, arm, drum_joint, line, settings.arm_length)
    if settings.arm_mass is not None:
        set_body_mass(ed, arm, "arm", settings.arm_mass, set())
    exclude = {regolith_link} if reg_joint is not None else set()
    if settings.drum_mass is not None:
        set_body_mass(ed, drum, "drum", settings.drum_mass, exclude)
    if settings.regolith_mass is not None:
        if reg_joint is None:
            reg_joint = add_regolith_link(ed, drum, regolith_link, line, settings.com_offset)
        set_own_mass(ed, regolith_link, settings.regolith_mass, "regolith_mass")
    if settings.com_offset is not None:
        set_com_offset(ed, drum, reg_joint, regolith_link, line, settings.com_offset)
        if others := ed.rigid_links(drum, exclude=exclude):
            ed.notes.append(
                f"links fixed to the drum ({', '.join(others)}) keep their places, so the "
                "combined a2 differs from com_offset"
            )
    for attr in ("damping", "friction"):
        for j, v in zip((arm_joint, drum_joint), getattr(settings, attr) or (), strict=False):
            j.dynamics = j.dynamics or yourdfpy.Dynamics()
            setattr(j.dynamics, attr, float(v))


def make_variant(
    source: str | Path | None = None, settings: VariantSettings | None = None, **kwargs: Any
) -> str:
    """URDF text of a validated variant; the arguments are those of :func:`build_variant`."""
    return build_variant(source, settings, **kwargs).text


def write_variant(
    out: str | Path,
    source: str | Path | None = None,
    settings: VariantSettings | None = None,
    *,
    force: bool = False,
    **kwargs: Any,
) -> Variant:
    """Build a variant (arguments as :func:`build_variant`) and write it to ``out`` (its folder
    created), atomically; ``force`` replaces ``out``, never the source (OutputExistsError)."""
    out = Path(out)
    src = Path(source) if source is not None else (None if "source_text" in kwargs else urdf_path())
    problem = None if src is None else input_file_problem(src)
    if problem is not None:
        raise UrdfParseError(f"{problem}; give the path of a .urdf file", src)
    if src is not None and out.exists() and os.path.samefile(out, src):
        raise OutputExistsError(
            "is the source URDF; a variant never overwrites its source: choose another --out", out
        )
    if out.exists() and not force:
        raise OutputExistsError(
            "already exists; choose another --out, or pass --force to replace it", out
        )
    if out.exists() and out.is_dir():
        raise UrdfError("is a folder; give the path of the .urdf file to write", out)
    variant = build_variant(source, settings, **kwargs)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(variant.text, encoding="utf-8")
        if not force and out.exists():
            raise OutputExistsError("appeared while the variant was being written", out)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return variant


def _note_dropped(text: str, notes: list[str]) -> None:
    kept = ("link", "joint", "material")
    if dropped := sorted({c.tag for c in ET.fromstring(text) if c.tag not in kept}):
        tags = ", ".join(f"<{t}>" for t in dropped)
        notes.append(f"yourdfpy keeps links, joints and materials only: dropped {tags} elements")


def _absolute_meshes(ed: Editor, folder: Path) -> None:
    changed = 0
    for lk in ed.robot.links:
        for item in [*lk.visuals, *lk.collisions]:
            mesh = item.geometry.mesh if item.geometry is not None else None
            if mesh is None or mesh.filename is None:
                continue
            if "://" not in (name := str(mesh.filename)) and not os.path.isabs(name):
                mesh.filename = str((folder / name).resolve())
                changed += 1
    if changed:
        ed.notes.append(f"{changed} relative mesh file name(s) made absolute (from {folder})")


def _to_text(urdf: yourdfpy.URDF, header: str) -> str:
    root = urdf.write_xml().getroot()
    if header:
        root.insert(0, etree.Comment(header))
    data = etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="utf-8")
    return data.decode("utf-8")


def _header(
    path: Path | None, settings: VariantSettings, robot: RobotModel, offset: np.ndarray
) -> str:
    from .. import __version__

    paper = robot.require_paper()
    c, th = paper.constants, paper.theta
    a2 = th[4] / (robot.gravity * paper.m2)
    changes = settings.changes() or {"(none)": ""}
    lines = [
        "",
        f"  A variant written by rassor-pin {__version__} (`rassor-pin variant`) from",
        f"  {path if path is not None else '<URDF text>'}, with:",
        *(f"    {k} = {v}" for k, v in changes.items()),
        "  Conventions: those of the source (arm horizontal at q1 = 0 and lifted by a positive",
        "  q1; drum's centre of mass on the arm's line at q2 = 0; friction in <dynamics damping",
        f"  friction>); `rassor-pin theta` checks them. q_offset used: {offset.tolist()} rad.",
        f"  Known: m1 = {c.m1:.9g} kg, a1 = {c.a1:.9g} m, m_ex = {c.m_ex:.9g} kg; "
        f"m_reg = {paper.m_reg:.9g} kg, m2 = {paper.m2:.9g} kg, a2 = {a2:.9g} m.",
        f"  theta at g = {robot.gravity:g} m/s^2: ["
        + ", ".join(f"{n}={v:.9g}" for n, v in zip(THETA_NAMES, th, strict=True))
        + "]",
        "",
    ]
    return "\n".join(lines).replace("--", "- -")
