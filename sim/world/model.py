"""MJCF (MuJoCo XML) of a whole 2D array: plates, the material between every pair of
neighbours in both directions, and the objects.

SI units inside the XML (m, kg, s); the builder takes mm. Bodies:

* ``plate{id}``: tile ``id``'s plate, on six joints at its top centre: slides
  ``px/py/pz{id}`` (array axes, relative to the tile's base) and hinges ``rz/ry/rx{id}``
  (R = Rz·Ry·Rx). Each joint has a force-limited servo (a ``general`` actuator,
  force = kp·(q* − q) + kv·(q̇* − q̇) clipped to the tile's force or torque limit) with
  the gains of :class:`sim.objects.specs.WorldSpec`; gravity is compensated. This is the
  tile's compliance and stall, as in the 1D model: where α > L the inextensible
  material holds the plates back.
* ``s{a}{axis}_{k}``: link k of the strip from tile ``a`` to its neighbour along +x or +y:
  the 1D model's chain of thin boxes, plate-wide, each on a bend hinge (about the strip's
  width) and, after the first, a stiff twist hinge (about its length), hung from plate a's
  edge and closed on the
  neighbour's facing edge by two ``connect`` equalities 2·``CLOSE`` mm apart (so the
  strip's end lies along that edge and takes up its roll).
* ``c{i}_{j}``: the corner between tiles (i, j) and (i+1, j+1), where no strip reaches: a
  kinematic height field filling it in plan, shaped as the surface spanned by the side
  edges of the four strips around it (see :func:`corner_xml`): the sheet runs on across
  the corner without a step, and objects cannot fall through it.
* one free body per object, named as its placement (a cylinder's collision shape is
  ``CYLINDER_PARTS`` capsules end to end).

Contacts: objects touch plates, strips, corners, the floor and each other; strips also touch
the floor (spheres at the ends of each link: low tiles can lay a trough on it);
plates and corners touch only objects.
"""

from __future__ import annotations

import math

from sim.objects.specs import ObjectSpec
from sim.world.layout import Placement, WorldLayout

MM = 1e-3
#: Half the distance (mm) between a strip's two closing points along the facing edge.
CLOSE = 60.0
#: Twist stiffness (N·m/rad) and damping (N·m·s/rad) of each strip link after the first:
#: a twist under an object's weight stays below a degree, the plates' rolls are hardly
#: resisted (their servos give 3 N·m).
TWIST_STIFFNESS = 2.0
TWIST_DAMPING = 0.01
#: Default length (mm) of a strip link: 4 links for L = 100 mm. Pass times agree with the
#: 1D model's 10 mm links within 0.1 s (tests/test_world_model.py, docs/world.md).
SEGMENT = 25.0
#: Capsules a cylinder's collision shape is made of (see :func:`object_xml`).
CYLINDER_PARTS = 4
#: Joint names of a plate, in the order of its six dofs (slides x, y, z; hinges z, y, x).
PLATE_JOINTS = ("px", "py", "pz", "rz", "ry", "rx")


def _f(*values: float) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def object_xml(p: Placement, z0: float) -> str:
    """Free body of one object with the solid object's inertia, centre at height ``z0``
    mm above tile ``p.tile``'s base (position set by the caller before stepping)."""
    obj: ObjectSpec = p.spec
    fr = _f(obj.friction, obj.torsional * MM, obj.rolling * MM)
    m = obj.mass
    common = (f'friction="{fr}" contype="1" conaffinity="1" condim="{obj.condim}" '
              f'priority="1" mass="0"')
    name = p.name
    if obj.shape == "cylinder":
        d, length = (v * MM for v in obj.size)
        rad = d / 2
        ixx = m * (3 * rad**2 + length**2) / 12
        diag = (ixx, m * rad**2 / 2, ixx)
        # capsules end to end along body y, together the 1D model's capsule of the same
        # overall length: a line contact (lying along a plate's edge or a strip) then gets
        # contact points spread along the length, not one point anywhere along the line
        # whose force would twist the cylinder about z
        core = max(length - 2 * rad, 4e-4)
        half = core / (2 * CYLINDER_PARTS)
        geom = "".join(
            f'<geom name="{name}_geom{k}" type="capsule" size="{_f(rad, half)}" '
            f'pos="0 {-core / 2 + (2 * k + 1) * half:.9g} 0" quat="0.7071068 0.7071068 0 0" '
            f'{common}/>' for k in range(CYLINDER_PARTS))
    elif obj.shape == "disk":
        d, h = (v * MM for v in obj.size)
        rad = d / 2
        ixx = m * (3 * rad**2 + h**2) / 12
        diag = (ixx, ixx, m * rad**2 / 2)
        geom = f'<geom name="{name}_geom" type="cylinder" size="{_f(rad, h / 2)}" {common}/>'
    elif obj.shape == "sphere":
        rad = obj.size[0] * MM / 2
        diag = (0.4 * m * rad * rad,) * 3
        geom = f'<geom name="{name}_geom" type="sphere" size="{rad:.9g}" {common}/>'
    else:  # cube or box
        sizes = tuple(obj.size) * 3 if len(obj.size) == 1 else tuple(obj.size)
        a, b, c = (v * MM for v in sizes[:3])
        diag = (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)
        geom = f'<geom name="{name}_geom" type="box" size="{_f(a / 2, b / 2, c / 2)}" {common}/>'
    cy, sy = math.cos(p.yaw / 2), math.sin(p.yaw / 2)
    return (f'<body name="{name}" pos="0 0 {z0 * MM:.9g}" quat="{_f(cy, 0, 0, sy)}">'
            f'<freejoint name="{name}"/>'
            f'<inertial pos="0 0 0" mass="{m:.9g}" diaginertia="{_f(*diag)}"/>{geom}</body>')


def segments(layout: WorldLayout, segment: float) -> int:
    """Links per strip: an even number ≥ 2 of about ``segment`` mm each (0 without
    material)."""
    if layout.material <= 0:
        return 0
    n = math.ceil(layout.material / segment - 1e-9)
    return max(2, n + (n % 2))


def strip_xml(layout: WorldLayout, name: str, a: tuple[int, int], axis: str, n: int,
              damping: float) -> str:
    """Nested link bodies of the strip ``name`` from plate ``a`` along ``axis``."""
    w = layout.world
    seg = layout.material * MM / n
    t = w.strip_thickness * MM
    lo = hi = w.plate_edge * MM / 2
    mass = w.strip_density * seg * w.plate_edge * MM * w.strip_real_thickness * MM
    fr = _f(w.friction, 0.005, 0.0001)
    half_plate = w.plate_edge * MM / 2
    c = CLOSE * MM
    if axis == "x":
        step, first = (seg, 0.0, 0.0), (half_plate, 0.0, 0.0)
        bend, twist = "0 1 0", "1 0 0"
        size = (seg / 2, (lo + hi) / 2, t / 2)
        centre = (seg / 2, (hi - lo) / 2, -t / 2)
        ends = ((seg, -c, 0), (seg, c, 0))
    else:
        step, first = (0.0, seg, 0.0), (0.0, half_plate, 0.0)
        bend, twist = "-1 0 0", "0 1 0"
        size = ((lo + hi) / 2, seg / 2, t / 2)
        centre = ((hi - lo) / 2, seg / 2, -t / 2)
        ends = ((-c, seg, 0), (c, seg, 0))
    # mass and inertia of a plate-wide strip on the centreline: the flaps over the corners
    # must not twist the strip by their weight
    e = w.plate_edge * MM
    if axis == "x":
        mid = (seg / 2, 0.0, -t / 2)
        inertia = (mass * (e * e + t * t) / 12, mass * (seg * seg + t * t) / 12,
                   mass * (seg * seg + e * e) / 12)
    else:
        mid = (0.0, seg / 2, -t / 2)
        inertia = (mass * (seg * seg + t * t) / 12, mass * (e * e + t * t) / 12,
                   mass * (seg * seg + e * e) / 12)
    joint = f'damping="{damping:.9g}" armature="1e-6"'
    # a wide inextensible strip resists twist (its edges would have to stretch), and its
    # first link lies along the plate edge it is fixed to: twist springs from link 1 on
    twist_joint = (f'stiffness="{TWIST_STIFFNESS:.9g}" damping="{TWIST_DAMPING:.9g}" '
                   f'armature="1e-6"')
    feet = ((0, 0, -t / 2), (2 * centre[0], 2 * centre[1], -t / 2))
    # the boundary of the corner patches on either side: both side edges at every joint
    # between links, from plate a's edge (k = 0) to the neighbour's (k = n)
    side_pts = ((0, -half_plate, 0), (0, half_plate, 0)) if axis == "x" else \
        ((-half_plate, 0, 0), (half_plate, 0, 0))

    def sides(k: int, at: tuple[float, ...]) -> str:
        return "".join(
            f'<site name="{name}_side{e}_{k}" '
            f'pos="{_f(*(a + b for a, b in zip(p, at, strict=True)))}" size="0.002"/>'
            for e, p in enumerate(side_pts))

    opening = []
    for k in range(n):
        pos = first if k == 0 else step
        opening.append(
            f'<body name="{name}_{k}" pos="{_f(*pos)}">'
            f'<joint name="{name}_b{k}" type="hinge" axis="{bend}" {joint}/>'
            + (f'<joint name="{name}_t{k}" type="hinge" axis="{twist}" {twist_joint}/>'
               if k > 0 else "") +
            f'<inertial pos="{_f(*mid)}" mass="{mass:.9g}" diaginertia="{_f(*inertia)}"/>'
            f'<geom type="box" size="{_f(*size)}" pos="{_f(*centre)}" mass="0" '
            f'friction="{fr}" contype="0" conaffinity="1" rgba=".2 .2 .2 1"/>'
            # the floor under a deep trough (low tiles): spheres at both ends of each link,
            # so no end of a link can pass through the floor (and an object with it)
            + "".join(f'<geom type="sphere" size="{t / 2:.9g}" pos="{_f(*p)}" mass="0" '
                      f'friction="{fr}" contype="2" conaffinity="0" group="3"/>'
                      for p in feet)
            + sides(k, (0, 0, 0))
            + (sides(n, step) if k == n - 1 else ""))
    sites = "".join(f'<site name="{name}_end{e}" pos="{_f(*p)}" size="0.002"/>'
                    for e, p in enumerate(ends))
    return "".join(opening) + sites + "</body>" * n


def _plate_xml(layout: WorldLayout, tid: int, index: tuple[int, int], strips: str) -> str:
    w = layout.world
    half = w.plate_edge * MM / 2
    th = w.plate_thickness * MM
    fr = _f(w.friction, 0.005, 0.0001)
    bx, by = layout.base(index)
    axes = ("1 0 0", "0 1 0", "0 0 1", "0 0 1", "0 1 0", "1 0 0")
    joints = "".join(
        f'<joint name="{j}{tid}" type="{"slide" if k < 3 else "hinge"}" axis="{ax}"/>'
        for k, (j, ax) in enumerate(zip(PLATE_JOINTS, axes, strict=True)))
    c = CLOSE * MM
    sites = (f'<site name="p{tid}_W0" pos="{_f(-half, -c, 0)}" size="0.002"/>'
             f'<site name="p{tid}_W1" pos="{_f(-half, c, 0)}" size="0.002"/>'
             f'<site name="p{tid}_S0" pos="{_f(-c, -half, 0)}" size="0.002"/>'
             f'<site name="p{tid}_S1" pos="{_f(c, -half, 0)}" size="0.002"/>')
    return (f'<body name="plate{tid}" pos="{_f(bx * MM, by * MM, 0)}" gravcomp="1">{joints}'
            f'<inertial pos="0 0 0" mass="{w.plate_mass}" '
            f'diaginertia="{_f(*[w.plate_inertia] * 3)}"/>'
            f'<geom name="plate{tid}" type="box" size="{_f(half, half, th / 2)}" '
            f'pos="{_f(0, 0, -th / 2)}" friction="{fr}" contype="0" conaffinity="1" '
            f'mass="0" rgba=".8 .6 .2 1"/>{sites}{strips}</body>')


def _actuators(layout: WorldLayout) -> str:
    w = layout.world
    out = []
    for tid in layout.tiles:
        for k, j in enumerate(PLATE_JOINTS):
            kp, inertia, limit = ((w.tile_kp, w.plate_mass, w.tile_force) if k < 3 else
                                  (w.tile_kp_rot, w.plate_inertia, w.tile_torque))
            kv = 2.0 * math.sqrt(kp * inertia)  # critically damped on the reflected inertia
            out.append(f'<general name="a_{j}{tid}" joint="{j}{tid}" gainprm="1" '
                       f'biastype="affine" biasprm="0 {-kp:.9g} {-kv:.9g}" '
                       f'forcelimited="true" forcerange="{_f(-limit, limit)}"/>')
    return "<actuator>" + "".join(out) + "</actuator>"


#: Gap (mm) left between a corner patch and the strips around it (in plan).
CRACK = 1.0
#: Grid points along each side of a corner patch's height field.
CORNER_GRID = 9
#: Height range (mm) a corner patch can span above its lowest point, and the thickness
#: (mm) of solid below that point (so nothing slips under a patch that moves up).
CORNER_RANGE = 150.0
CORNER_BASE = 5.0


def corner_half(layout: WorldLayout) -> float:
    """Half the side (mm) of a corner patch in plan: it fills the corner between the four
    strips but for ``CRACK``."""
    return max((layout.spacing - layout.edge) / 2 - CRACK, 1.0)


def corner_xml(layout: WorldLayout, i: int, j: int) -> tuple[str, str]:
    """The corner patch between tiles (i, j) and (i+1, j+1), as (asset, body): a kinematic
    (mocap) height field of ``CORNER_GRID``² points that fills the corner in plan.
    :class:`sim.world.corners.CornerPatches` shapes it from the side edges of the four
    strips around it, so the sheet is continuous from strip to strip across the corner and
    rises, sags and tilts with them (its few grams of mass are left out)."""
    w = layout.world
    half = corner_half(layout) * MM
    cx, cy = (i + 0.5) * layout.spacing * MM, (j + 0.5) * layout.spacing * MM
    fr = _f(w.friction, 0.005, 0.0001)
    name = corner_name(i, j)
    asset = (f'<hfield name="{name}" nrow="{CORNER_GRID}" ncol="{CORNER_GRID}" '
             f'size="{_f(half, half, CORNER_RANGE * MM, CORNER_BASE * MM)}"/>')
    body = (f'<body name="{name}" mocap="true" pos="{_f(cx, cy, 0.05)}">'
            f'<geom type="hfield" hfield="{name}" friction="{fr}" contype="0" '
            f'conaffinity="1" rgba=".2 .2 .2 1"/></body>')
    return asset, body


def corner_name(i: int, j: int) -> str:
    """Body (and height field) name of the corner patch between tiles (i, j) and
    (i+1, j+1)."""
    return f"c{i}_{j}"


def corner_holds(layout: WorldLayout, i: int, j: int, n: int) -> list[list[str]]:
    """Site names of the corner patch (i, j)'s boundary, for strips of ``n`` links: the
    facing side edges of the strips to its south and north (west to east) and to its west
    and east (south to north), ``n + 1`` points each."""
    ids = {idx: tid for tid, idx in layout.tiles.items()}
    edges = [(strip_name(ids[(i, j)], "x"), 1), (strip_name(ids[(i, j + 1)], "x"), 0),
             (strip_name(ids[(i, j)], "y"), 1), (strip_name(ids[(i + 1, j)], "y"), 0)]
    return [[f"{s}_side{e}_{k}" for k in range(n + 1)] for s, e in edges]


def strip_name(tid: int, axis: str) -> str:
    """Body-name prefix of the strip from tile ``tid`` along ``axis`` ("x" or "y")."""
    return f"s{tid}{axis}"


def build_xml(layout: WorldLayout, timestep: float, segment: float = SEGMENT,
              damping: float | None = None, corners: bool = True) -> str:
    """The MJCF string of ``layout`` at ``timestep`` s with strip links of about
    ``segment`` mm."""
    w = layout.world
    n = segments(layout, segment)
    ids = {idx: tid for tid, idx in layout.tiles.items()}
    damp = w.strip_damping if damping is None else damping
    strips: dict[int, list[str]] = {tid: [] for tid in layout.tiles}
    eqs = []
    if n:
        for a, b, axis in layout.links():
            ta, tb = ids[a], ids[b]
            name = strip_name(ta, axis)
            strips[ta].append(strip_xml(layout, name, a, axis, n, damp))
            side = "W" if axis == "x" else "S"
            for e in (0, 1):
                eqs.append(f'<connect name="{name}_close{e}" site1="{name}_end{e}" '
                           f'site2="p{tb}_{side}{e}" solref="0.004 1" '
                           f'solimp="0.95 0.99 0.001"/>')
    plates = "".join(_plate_xml(layout, tid, idx, "".join(strips[tid]))
                     for tid, idx in layout.tiles.items())
    assets = ""
    if n and corners:
        for j in range(layout.rows - 1):
            for i in range(layout.cols - 1):
                asset, body = corner_xml(layout, i, j)
                assets += asset
                plates += body
    fr = _f(w.friction, 0.005, 0.0001)
    extent = _f(max(1.0, (layout.cols + 1) * layout.spacing * MM),
                max(1.0, (layout.rows + 1) * layout.spacing * MM), 0.1)
    objects = "".join(object_xml(p, 200.0) for p in layout.objects)
    return (
        '<mujoco model="world">'
        f'<option timestep="{timestep:.9g}" integrator="implicitfast" cone="pyramidal" '
        'solver="Newton" iterations="30" ls_iterations="10" gravity="0 0 -9.81">'
        '<flag multiccd="enable"/></option>'
        + (f"<asset>{assets}</asset>" if assets else "")
        + '<worldbody>'
        f'<geom name="floor" type="plane" size="{extent}" contype="0" conaffinity="3" '
        f'friction="{fr}"/>'
        + plates + objects
        + "</worldbody>"
        + (f"<equality>{''.join(eqs)}</equality>" if eqs else "")
        + _actuators(layout)
        + "</mujoco>"
    )
