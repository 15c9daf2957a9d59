"""MuJoCo's own deformable beside our tiers: a flexcomp soft hemisphere pressed and slid on a plane.

The body is our default fingertip's shape: a solid hemisphere of radius R whose flat top (the base the
cantilevers grow from) is pinned to the stage, whose joints are set to the profile every step (flex
elasticity does not take a mocap body), so the stage moves as ours does. It is meshed as vertical
columns on a square grid of the same spacing as our cantilever grid, graded layers of hexahedra split
into tetrahedra, so the bottom surface carries one flex vertex per cantilever of ours; MuJoCo collides
each flex vertex with the plane (one contact per vertex in contact), so "contact vertices" and our
contact nodes count the same thing. Columns beyond ``body_radius`` from the axis never touch at 1 mm
depth and are left out to keep the dof count down.

MuJoCo's contacts are soft constraints with one friction coefficient: a contact "sticks" in its cone's
interior while it still creeps at a velocity set by its regularisation, so we classify each contact two
ways: by its vertex's tangential speed against the plate (below ``STICK_SPEED_FRACTION`` of the slide
speed) and by whether its friction force lies on the cone (|f_t| >= 0.99 mu f_n).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from fingertip_sim.model.state import FloatArray, StageInput

# A contact sticks when its vertex slides slower than this fraction of the stage's slide speed.
STICK_SPEED_FRACTION = 0.05
# A contact slips when its friction force reaches this fraction of mu times its normal force.
ON_CONE = 0.99


@dataclasses.dataclass(frozen=True)
class FlexScene:
    """The flexcomp fingertip and its MuJoCo settings (SI units)."""

    radius: float = 0.010
    spacing: float = 0.25e-3  # in-plane grid spacing of the contact surface (our node_spacing)
    body_radius: float = 5.5e-3  # columns kept within this distance of the axis
    layers: tuple[float, ...] = (0.0, 0.04, 0.12, 0.35, 1.0)  # point layers as fractions of the column height
    young: float = 1.5e5  # our FingertipConfig.youngs_modulus
    poisson: float = 0.3
    damping: float = 6.7e-4  # Rayleigh damping [s]: our viscosity 100 Pa s over E
    density: float = 1100.0
    mass_scale: float = 1.0  # vertex masses times this (explicit elasticity's stable step grows as its root)
    mu: float = 0.8  # MuJoCo has one coefficient: our kinetic one
    dt: float = 1e-3
    solver: str = "Newton"
    integrator: str = "implicitfast"
    contact_timeconst: float = 2e-3  # solref[0]: MuJoCo's contact stiffness as a time constant [s]
    solimp: str = "0.99 0.999 0.0001"  # near-hard contacts: the plate's force comes from the body's elasticity
    vertex_radius: float = 0.05e-3  # flex radius: each vertex is a sphere of this radius against the plate

    @property
    def label(self) -> str:
        return (
            f"h={self.spacing * 1e3:g}mm dt={self.dt:g}s {self.solver}/{self.integrator} "
            f"E={self.young:g} nu={self.poisson:g} mass x{self.mass_scale:g}"
        )


def hemisphere_mesh(scene: FlexScene) -> tuple[FloatArray, np.ndarray, np.ndarray]:
    """Points (stage frame, z up from the undeformed tip), tetrahedra and the pinned points' ids."""
    r, h = scene.radius, scene.spacing
    n = int(np.floor(scene.body_radius / h))
    ij = [(i, j) for i in range(-n, n + 1) for j in range(-n, n + 1)]
    inside = {(i, j) for i, j in ij if np.hypot(i, j) * h <= scene.body_radius}
    # A cell is kept when all four corners are inside; only its corners become columns.
    cells = [(i, j) for i, j in inside if {(i + 1, j), (i, j + 1), (i + 1, j + 1)} <= inside]
    used = sorted({(i + a, j + b) for i, j in cells for a in (0, 1) for b in (0, 1)})
    col = {c: k for k, c in enumerate(used)}
    nl = len(scene.layers)
    pts = np.empty((len(used) * nl, 3))
    for k, (i, j) in enumerate(used):
        x, y = i * h, j * h
        bottom = r - np.sqrt(r * r - x * x - y * y)
        for layer, f in enumerate(scene.layers):
            pts[layer * len(used) + k] = (x, y, bottom + f * (r - bottom))
    # Kuhn split of each hexahedron into 6 tetrahedra along its main diagonal (conforming across cells).
    perms = ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0))
    tets = []
    for i, j in cells:
        for layer in range(nl - 1):
            for p in perms:
                corner = [0, 0, 0]
                ids = []
                for step in (None, *p):
                    if step is not None:
                        corner[step] = 1
                    ids.append((layer + corner[2]) * len(used) + col[(i + corner[0], j + corner[1])])
                tets.append(ids)
    pinned = np.arange((nl - 1) * len(used), nl * len(used))
    return pts, np.asarray(tets, dtype=np.int64), pinned


def model_xml(scene: FlexScene) -> str:
    pts, tets, pinned = hemisphere_mesh(scene)
    top = scene.radius
    volume = float(np.sum(np.abs(np.einsum("ij,ij->i", np.cross(pts[tets[:, 1]] - pts[tets[:, 0]],
                                                                  pts[tets[:, 2]] - pts[tets[:, 0]]),
                                             pts[tets[:, 3]] - pts[tets[:, 0]]))) / 6.0)
    mass = scene.density * volume * scene.mass_scale
    # Stage frame: origin on the flat top, points hang below it; the stage starts with the tip on the plate.
    local = pts - np.array([0.0, 0.0, top])
    point = " ".join(f"{v:.7g}" for v in local.ravel())
    element = " ".join(str(int(v)) for v in tets.ravel())
    pin = " ".join(str(int(v)) for v in pinned)
    return f"""
<mujoco>
  <option timestep="{scene.dt}" gravity="0 0 0" cone="elliptic" solver="{scene.solver}"
          integrator="{scene.integrator}" tolerance="1e-8"/>
  <size memory="400M"/>
  <worldbody>
    <geom name="plate" type="plane" size="0.05 0.05 0.01" friction="{scene.mu} 0.005 0.0001"/>
    <body name="stage" pos="0 0 {top + scene.vertex_radius}">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1e-4 1e-4 1e-4"/>
      <flexcomp name="tip" type="direct" dim="3" radius="{scene.vertex_radius}" mass="{mass}"
                inertiabox="{scene.spacing}" point="{point}" element="{element}">
        <pin id="{pin}"/>
        <elasticity young="{scene.young}" poisson="{scene.poisson}" damping="{scene.damping}"/>
        <contact condim="3" friction="{scene.mu} 0.005 0.0001" selfcollide="none"
                 solref="{scene.contact_timeconst} 1" solimp="{scene.solimp}"/>
      </flexcomp>
    </body>
  </worldbody>
</mujoco>"""


@dataclasses.dataclass(frozen=True)
class FlexResult:
    label: str
    vertices: int  # flex vertices (free + pinned)
    dofs: int
    steps: int
    stable: bool
    step_us_median: float  # wall time per mj_step incl. setting the stage [us]
    contact_vertices: int  # vertices in contact at the end of the press
    normal_force: float  # at the end of the press [N]
    penetration: float  # deepest vertex into the plate at the end of the press [m]
    normal_end: float  # at the end of the run [N] (a heavy body is still settling when the press ends)
    friction_end: float  # tangential force at the end of the run [N]
    # Per step (only for a stable run): stage x, friction force, fraction of contacts sticking by speed and by cone.
    x: list[float]
    friction: list[float]
    stick_by_speed: list[float]
    stick_by_cone: list[float]
    slip_speed: list[float]  # median over the contacts of the vertex's speed over the plate / the slide speed
    penetration_end: float  # deepest vertex into the plate at the end of the run [m]
    version: str

    def at(self, x: float) -> tuple[float, float, float]:
        """Friction force and the two stick fractions at the first step whose stage x reaches ``x``."""
        k = next((i for i, xi in enumerate(self.x) if xi >= x - 1e-12), None)
        if k is None:
            return math.nan, math.nan, math.nan
        return self.friction[k], self.stick_by_speed[k], self.stick_by_cone[k]


def run(profile: Sequence[StageInput], scene: FlexScene, *, record: bool = True) -> FlexResult:
    """Drive the flexcomp fingertip's stage along ``profile``; per-step cost and what the contacts report."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(model_xml(scene))
    data = mujoco.MjData(model)
    vert0 = int(model.flex_vertadr[0])
    nvert = int(model.flex_vertnum[0])
    times = np.empty(len(profile))
    xs, fric, by_speed, by_cone, slip = [], [], [], [], []
    mujoco.mj_forward(model, data)
    prev = data.flexvert_xpos[vert0 : vert0 + nvert].copy()
    wrench = np.zeros(6)
    stable = True
    contact_vertices, normal_press, penetration, normal_end, penetration_end = 0, 0.0, 0.0, 0.0, 0.0
    slide_speed = max((abs(s.vx) for s in profile), default=0.0) or 1e-3
    pressed = next((k for k, s in enumerate(profile) if s.x != 0.0), len(profile)) - 1
    depth_prev = 0.0
    bound = 2.0 * max((s.depth for s in profile), default=0.0) or 2e-3
    for k, stage in enumerate(profile):
        t0 = time.perf_counter_ns()
        # The stage is prescribed (as ours is): its joints are set, not integrated.
        data.qpos[:3] = (stage.x, stage.y, -stage.depth)
        data.qvel[:3] = (stage.vx, stage.vy, (stage.depth - depth_prev) / scene.dt)
        depth_prev = stage.depth
        mujoco.mj_step(model, data)
        times[k] = time.perf_counter_ns() - t0
        pos = data.flexvert_xpos[vert0 : vert0 + nvert]
        # Diverged: a vertex has left its rest place (on the stage) by more than twice the press depth.
        if not np.all(np.isfinite(data.qpos)) or float(np.max(np.abs(data.qpos[3:]))) > bound:
            stable = False
            break
        if record or k == pressed or k == len(profile) - 1:
            ft = np.zeros(3)
            n_stick_c = 0
            speeds = []
            for c in range(data.ncon):
                con = data.contact[c]
                mujoco.mj_contactForce(model, data, c, wrench)
                frame = con.frame.reshape(3, 3)
                ft += frame.T @ wrench[:3]
                v = int(con.vert[1]) - vert0 if con.vert[1] >= 0 else -1
                tang = float(np.hypot(wrench[1], wrench[2]))
                n_stick_c += tang < ON_CONE * scene.mu * max(float(wrench[0]), 1e-300)
                if v >= 0:
                    vel = (pos[v] - prev[v]) / scene.dt
                    speeds.append(float(np.hypot(vel[0], vel[1])) / slide_speed)
            ncon = max(data.ncon, 1)
            n_stick_v = sum(sp < STICK_SPEED_FRACTION for sp in speeds)
            slip.append(float(np.median(speeds)) if speeds else 0.0)
            penetration_end = -min((float(data.contact[c].dist) for c in range(data.ncon)), default=0.0)
            xs.append(stage.x)
            fric.append(float(ft[0]))
            by_speed.append(n_stick_v / ncon)
            by_cone.append(n_stick_c / ncon)
            normal_end = float(ft[2])
            if k == pressed:
                penetration = -min((float(data.contact[c].dist) for c in range(data.ncon)), default=0.0)
                contact_vertices, normal_press = data.ncon, float(ft[2])
        prev = pos.copy()
    done = len(xs) if record else 0
    return FlexResult(
        label=scene.label,
        vertices=nvert,
        dofs=int(model.nv),
        steps=int(np.count_nonzero(times[: k + 1])),
        stable=stable,
        step_us_median=float(np.median(times[: k + 1])) / 1e3,
        contact_vertices=contact_vertices,
        normal_force=normal_press,
        penetration=penetration,
        normal_end=normal_end if stable else float("nan"),
        friction_end=fric[-1] if fric and stable else float("nan"),
        x=xs[:done],
        friction=fric[:done],
        stick_by_speed=by_speed[:done],
        stick_by_cone=by_cone[:done],
        slip_speed=slip[:done],
        penetration_end=penetration_end if stable else float("nan"),
        version=mujoco.__version__,
    )


# Stage displacements [m] at which the partial-slip table samples every model.
SAMPLE_X = (0.05e-3, 0.25e-3, 0.75e-3, 1.25e-3, 2.25e-3, 4.5e-3)


@dataclasses.dataclass(frozen=True)
class Case:
    scene: FlexScene
    steps: int | None = None  # None: the whole run; else a cost sample of the first steps (press + a little slide)
    note: str = ""


def matrix(quick: bool) -> list[Case]:
    """The settings the bench runs: where the flex is unstable, where its contacts hold, and its cost by spacing."""
    coarse = FlexScene(spacing=1e-3, integrator="discrete", mass_scale=1000.0)
    if quick:
        return [Case(coarse, 60, "cost sample"), Case(dataclasses.replace(coarse, integrator="Euler"), 60)]
    real = dataclasses.replace(coarse, mass_scale=1.0)
    return [
        Case(dataclasses.replace(real, integrator="Euler"), None, "explicit elasticity"),
        Case(dataclasses.replace(coarse, integrator="Euler"), None, "explicit elasticity"),
        Case(real, None, "real density"),
        Case(dataclasses.replace(real, solimp="0.9999 0.99999 0.0001"), 60, "real density, harder solimp; cost sample"),
        Case(dataclasses.replace(real, dt=1e-4, contact_timeconst=2e-4), 600, "real density; cost sample"),
        Case(dataclasses.replace(coarse, mass_scale=100.0), None, ""),
        Case(coarse, None, ""),
        Case(dataclasses.replace(coarse, mass_scale=1e4), None, ""),
        Case(dataclasses.replace(coarse, spacing=0.5e-3), None, ""),
        Case(dataclasses.replace(coarse, spacing=0.25e-3), None, "our default spacing"),
    ]


def thin_curves(row: dict[str, object]) -> None:
    """Replace a run's per-step curves by their values at ``SAMPLE_X`` (what the bench's table shows)."""
    curves = {key: row.pop(key) for key in ("x", "friction", "stick_by_speed", "stick_by_cone", "slip_speed")}
    xs = curves["x"]
    assert isinstance(xs, list)
    samples = []
    for x in SAMPLE_X:
        k = next((i for i, xi in enumerate(xs) if xi >= x - 1e-12), None)
        samples.append(None if k is None else [curves[key][k] for key in curves])  # type: ignore[index]
    row["samples"] = samples  # per SAMPLE_X: stage x, friction, stick by speed, stick by cone, slip speed


def measure(
    profile_at: Callable[[float], Sequence[StageInput]], cases: Sequence[Case]
) -> list[dict[str, object]]:
    """Each case's result as a JSON-ready dict (curves only for whole runs); ``profile_at(dt)`` is the scene."""
    out = []
    for case in cases:
        profile = profile_at(case.scene.dt)
        steps = len(profile) if case.steps is None else case.steps
        print(f"  mujoco flexcomp: {case.scene.label} ({steps} steps)", flush=True)
        result = run(profile[:steps], case.scene, record=case.steps is None)
        row = dataclasses.asdict(result)
        row["note"] = case.note
        row["whole_run"] = case.steps is None and result.stable
        thin_curves(row)
        row["spacing"] = case.scene.spacing
        row["dt"] = case.scene.dt
        row["mu"] = case.scene.mu
        out.append(row)
    return out
