"""Axisymmetric r-z magnetostatics of the generator: scikit-fem (P2 triangles) on a gmsh mesh.

Unknown: the stream function psi = r A_theta [Wb/rad], so that B_r = -(1/r) dpsi/dz and
B_z = (1/r) dpsi/dr, and 2 pi psi(r, z) is the flux through the circle of radius r at height z.
The magnets enter through their remanence (B = mu0 mu_r H + Br), linear iron through nu = 1/mu,
coil currents through their azimuthal current density J [A/m^2]. Per unit 2 pi, the energy
functional is

    Pi(psi) = int [ nu |grad psi|^2 / (2 r) - nu (Br_z dpsi/dr - Br_r dpsi/dz) - J psi ] dr dz,

whose stationary point gives K psi = f with K_ij = int nu/r grad phi_i . grad phi_j and
f_i = int nu (Br_z d_r phi_i - Br_r d_z phi_i) + J phi_i. psi = 0 on the axis (exact) and on the
outer box (truncation: the box margins are mesh settings; the air-only check against the
analytic ring model measures their effect).

Nonlinear iron (``Materials.iron_curve``, a `materials.BHCurve`): in the iron the term
nu |grad psi|^2 / (2 r) becomes r w(B), w(B) = int_0^B H db, B = |grad psi| / r. Pi stays convex
(H rises with B), and Newton's method solves the stationary point: tangent
K_t = int [nu/r grad phi_i . grad phi_j + 2 nu'(B^2) / r^3 (grad psi . grad phi_i)(grad psi . grad phi_j)],
residual R = int nu/r grad psi . grad phi_i - f_i, backtracking on |R| (`solve_position`'s
``newton_tol``). The coenergy is then -2 pi Pi(psi*) (for linear iron this is pi f . psi), so
the virtual-work check F = dW'/dx holds for both.

Per mover position the mesh is rebuilt (gmsh, OCC fragments, so every interface is a mesh line)
with a fine band across the air gap. Outputs per position: flux per turn of each coil, the axial
force on the mover by Arkkio's volume form of the Maxwell stress over the whole gap band, the
magnetic coenergy (whose x-derivative is the same force, the virtual-work check), the field
energy, and the peak |B| in the iron (a saturation warning sign for the linear model).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .geometry import GeneratorGeometry
from .materials import MU0, Materials

AIR, BAND, IRON, MAGNET, COIL = 0, 1, 2, 3, 4
"""Region codes of the mesh elements."""


@dataclass(frozen=True)
class MeshSettings:
    """Target element sizes [m] and the air margins of the truncated domain [m].

    The defaults are the study's level (about 0.7 s a position on one core); `coarse()` is the
    test level and `fine()` the convergence-report level.
    """

    gap_size: float = 0.0005  # across the air-gap band
    active_size: float = 0.0015  # magnets, teeth, coils
    far_size: float = 0.008  # outer air, yoke back
    margin_r: float = 0.020  # air beyond the stator outer radius
    margin_z: float = 0.050  # air beyond each stator end
    order: int = 2  # Lagrange order (1 or 2)

    def __post_init__(self) -> None:
        for name in ("gap_size", "active_size", "far_size", "margin_r", "margin_z"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(f"MeshSettings.{name} = {value!r}: accepted range is a finite number > 0")
        if self.order not in (1, 2):
            raise ParameterError(f"MeshSettings.order = {self.order!r}: accepted values are 1 and 2")

    @staticmethod
    def coarse() -> MeshSettings:
        return MeshSettings(gap_size=0.0010, active_size=0.0025, far_size=0.010)

    @staticmethod
    def fine() -> MeshSettings:
        return MeshSettings(gap_size=0.00025, active_size=0.0008, far_size=0.006)

    def scaled(self, factor: float) -> MeshSettings:
        """All element sizes times `factor` (margins unchanged)."""
        return dataclasses.replace(self, gap_size=self.gap_size * factor,
                                   active_size=self.active_size * factor,
                                   far_size=self.far_size * factor)


@dataclass(frozen=True)
class PositionResult:
    """Field quantities at one mover position x [m]."""

    position: float  # mover centre z [m]
    coil_flux: np.ndarray  # flux per turn of each coil [Wb], shape (slots,)
    force: float  # axial force on the mover, Arkkio's Maxwell-stress form [N]
    coenergy: float  # magnetic coenergy W' = 1/2 int B.Br/mu dV [J]; F = dW'/dx
    energy: float  # field energy W = int |B - Br|^2 / (2 mu) dV [J]
    iron_b_max: float  # largest |B| at a quadrature point in the iron [T]
    dofs: int  # unknowns of the linear system
    newton_iterations: int = 0  # Newton steps of the nonlinear-iron solve (0: linear iron)


# -- mesh ---------------------------------------------------------------------------------------
_GMSH_READY = False


def _gmsh():
    """gmsh, initialised once per process, quiet and single-threaded (the study's workers each
    own one core, so meshing threads would only compete)."""
    global _GMSH_READY
    import gmsh

    if not _GMSH_READY:
        gmsh.initialize(readConfigFiles=False, interruptible=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        _GMSH_READY = True
    return gmsh


def _rects(geometry: GeneratorGeometry, x: float) -> list[tuple[int, int, float, float, float, float]]:
    """(region, index, r0, r1, z0, z1) of every solid region with the mover at x."""
    g = geometry
    rs, rm, ri = g.support_radius, g.magnet_outer_radius, g.stator_inner_radius
    rb, ro = ri + g.slot_depth, g.outer_radius
    half = g.stator_length / 2
    out: list[tuple[int, int, float, float, float, float]] = []
    for k, ring in enumerate(g.magnet_rings()):
        out.append((MAGNET, k, rs, rm, ring.z_lo + x, ring.z_hi + x))
    out.append((IRON, 0, rb, ro, -half, half))  # yoke
    edges = [-half]
    tooth = AIR if g.slotless else IRON  # slotless: the teeth (and tips) become air
    for k, zc in enumerate(g.slot_centres()):
        lo, hi = zc - g.slot_width / 2, zc + g.slot_width / 2
        out.append((tooth, 0, ri, rb, edges[-1], lo))  # tooth before slot k (an end tooth first)
        if g.slot_opening is None:
            out.append((COIL, k, ri, rb, lo, hi))
        else:
            rt = ri + g.tip_height
            out.append((COIL, k, rt, rb, lo, hi))
            o = g.slot_opening / 2
            out.append((tooth, 0, ri, rt, lo, zc - o))  # tooth tips
            out.append((AIR, 0, ri, rt, zc - o, zc + o))  # slot mouth
            out.append((tooth, 0, ri, rt, zc + o, hi))
        edges.append(hi)
    out.append((tooth, 0, ri, rb, edges[-1], half))
    return [r for r in out if r[3] - r[2] > 1e-12 and r[5] - r[4] > 1e-12]


def domain(geometry: GeneratorGeometry, mesh: MeshSettings) -> tuple[float, float]:
    """(R, Z): the truncated domain is 0 <= r <= R, |z| <= Z [m]."""
    return geometry.outer_radius + mesh.margin_r, geometry.stator_length / 2 + mesh.margin_z


def check_position(geometry: GeneratorGeometry, mesh: MeshSettings, x: float) -> None:
    _, zmax = domain(geometry, mesh)
    limit = zmax - geometry.mover_length / 2 - 0.005
    if not (math.isfinite(x) and abs(x) <= limit):
        raise ParameterError(f"mover position {x!r} m: accepted range is |x| <= {limit:.4g} m "
                             "(the mover must stay 5 mm inside the modelled air box)")


def build_mesh(geometry: GeneratorGeometry, x: float, mesh: MeshSettings):
    """Triangulate the r-z half plane with the mover at x.

    Returns ``(points, triangles, region, index)``: points (2, n) as (r, z) [m], triangles
    (3, m) node indices, and per triangle its region code and its magnet/coil index.
    """
    check_position(geometry, mesh, x)
    gmsh = _gmsh()
    occ = gmsh.model.occ
    gmsh.clear()
    gmsh.model.add("generator")
    rmax, zmax = domain(geometry, mesh)
    rects = _rects(geometry, x)
    rm, ri = geometry.magnet_outer_radius, geometry.stator_inner_radius
    tags = [occ.addRectangle(0.0, -zmax, 0.0, rmax, 2 * zmax)]
    tags.append(occ.addRectangle(rm, -zmax, 0.0, ri - rm, 2 * zmax))  # the gap band
    for _, _, r0, r1, z0, z1 in rects:
        tags.append(occ.addRectangle(r0, z0, 0.0, r1 - r0, z1 - z0))
    occ.fragment([(2, tags[0])], [(2, t) for t in tags[1:]])
    occ.synchronize()

    field = gmsh.model.mesh.field
    half = geometry.stator_length / 2
    zone = half + 0.5 * mesh.margin_z
    boxes = [
        (mesh.gap_size, rm, ri, -zmax, zmax),
        (mesh.active_size, geometry.support_radius, ri + geometry.slot_depth, -zone, zone),
    ]
    ids = []
    for size, r0, r1, z0, z1 in boxes:
        b = field.add("Box")
        field.setNumber(b, "VIn", size)
        field.setNumber(b, "VOut", mesh.far_size)
        field.setNumber(b, "XMin", r0)
        field.setNumber(b, "XMax", r1)
        field.setNumber(b, "YMin", z0)
        field.setNumber(b, "YMax", z1)
        field.setNumber(b, "Thickness", 0.5 * min(mesh.margin_r, mesh.margin_z))
        ids.append(b)
    m = field.add("Min")
    field.setNumbers(m, "FieldsList", ids)
    field.setAsBackgroundMesh(m)
    for name, value in (("Mesh.MeshSizeExtendFromBoundary", 0), ("Mesh.MeshSizeFromPoints", 0),
                        ("Mesh.MeshSizeFromCurvature", 0), ("Mesh.Algorithm", 5),
                        ("Mesh.RandomSeed", 1.0)):
        gmsh.option.setNumber(name, value)
    gmsh.model.mesh.generate(2)

    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    lookup = np.zeros(int(node_tags.max()) + 1, dtype=np.int64)
    lookup[node_tags.astype(np.int64)] = np.arange(node_tags.size)
    _, elem_nodes = gmsh.model.mesh.getElementsByType(2)
    tri = lookup[elem_nodes.astype(np.int64)].reshape(-1, 3).T
    points = coords.reshape(-1, 3)[:, :2].T.copy()
    gmsh.clear()

    # Orient every triangle counter-clockwise in (r, z).
    p0, p1, p2 = (points[:, tri[i]] for i in range(3))
    det = (p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0])
    flip = det < 0
    tri[1, flip], tri[2, flip] = tri[2, flip].copy(), tri[1, flip].copy()

    centroid = points[:, tri].mean(axis=1)
    region = np.full(tri.shape[1], AIR, dtype=np.int64)
    index = np.zeros(tri.shape[1], dtype=np.int64)
    cr, cz = centroid
    region[(cr > rm) & (cr < ri)] = BAND
    for code, k, r0, r1, z0, z1 in rects:
        inside = (cr > r0) & (cr < r1) & (cz > z0) & (cz < z1)
        region[inside] = code
        index[inside] = k
    return points, tri, region, index


# -- solve --------------------------------------------------------------------------------------
def _forms():
    from skfem import BilinearForm, Functional, LinearForm
    from skfem.helpers import dot, grad

    @BilinearForm
    def stiffness(u, v, w):
        return w.nu / w.x[0] * dot(grad(u), grad(v))

    @LinearForm
    def source(v, w):
        return w.nu * (w.brz * grad(v)[0] - w.brr * grad(v)[1]) + w.j * v

    @Functional
    def integral(w):
        return w.psi

    @Functional
    def arkkio(w):
        return w.psi.grad[0] * w.psi.grad[1] / w.x[0]

    @Functional
    def energy(w):
        r = w.x[0]
        br = -w.psi.grad[1] / r - w.brr
        bz = w.psi.grad[0] / r - w.brz
        return w.nu * r * (br * br + bz * bz)

    return stiffness, source, integral, arkkio, energy


def _nonlinear_forms(curve):
    """Tangent, internal force and stored energy of the nonlinear-iron functional (module doc)."""
    from skfem import BilinearForm, Functional, LinearForm
    from skfem.helpers import dot, grad

    def parts(w):
        r = w.x[0]
        g = w.psi.grad
        b2 = (g[0] ** 2 + g[1] ** 2) / r ** 2
        nu_fe, dnu_fe, w_fe = curve.reluctivity(b2)
        iron = w.iron > 0.5
        return r, g, b2, np.where(iron, nu_fe, w.nu), np.where(iron, dnu_fe, 0.0), iron, w_fe

    @BilinearForm
    def tangent(u, v, w):
        r, g, _, nu, dnu, _, _ = parts(w)
        gu, gv = grad(u), grad(v)
        return nu / r * dot(gu, gv) + 2 * dnu / r ** 3 * dot(g, gu) * dot(g, gv)

    @LinearForm
    def internal(v, w):
        r, g, _, nu, _, _, _ = parts(w)
        return nu / r * dot(g, grad(v))

    @Functional
    def stored(w):
        # r w(B) in the iron, nu |grad psi|^2 / (2 r) elsewhere (the quadratic part of Pi)
        r, g, b2, nu, _, iron, w_fe = parts(w)
        return np.where(iron, r * w_fe, nu * r * b2 / 2)

    return tangent, internal, stored


def solve_position(geometry: GeneratorGeometry, x: float, *, materials: Materials | None = None,
                   mesh: MeshSettings | None = None, field_out: dict | None = None,
                   ampere_turns: float = 0.0, magnets: bool = True, newton_tol: float = 1e-9,
                   newton_max: int = 60) -> PositionResult:
    """Solve the magnetostatic field with the mover centred at x [m].

    ``ampere_turns``: N I per coil [A], each coil carrying it in its series sense
    (`GeneratorGeometry.coil_polarity`) spread uniformly over its cross-section; ``magnets``
    False switches the remanence off (the inductance solve). With ``materials.iron_curve`` the
    iron is nonlinear: Newton from the linear solution, until the residual is below
    ``newton_tol`` times the source norm (SimulationError after ``newton_max`` steps).
    If `field_out` is a dict, it receives the mesh (``points`` (2, n), ``triangles`` (3, m),
    ``region`` (m,)) and ``psi`` (n,) at the mesh vertices [Wb/rad], for plotting flux lines.
    """
    from skfem import Basis, ElementTriP0, ElementTriP1, ElementTriP2, MeshTri

    materials = materials or Materials()
    mesh = mesh or MeshSettings()
    points, tri, region, index = build_mesh(geometry, x, mesh)
    m = MeshTri(np.ascontiguousarray(points), np.ascontiguousarray(tri), sort_t=False, validate=False)
    element = ElementTriP2() if mesh.order == 2 else ElementTriP1()
    basis = Basis(m, element, intorder=4)
    basis0 = basis.with_element(ElementTriP0())

    mu_r = np.ones(tri.shape[1])
    mu_r[region == IRON] = materials.iron_mu_r
    mu_r[region == MAGNET] = materials.magnet_mu_r
    nu = 1.0 / (MU0 * mu_r)
    brr = np.zeros(tri.shape[1])
    brz = np.zeros(tri.shape[1])
    rings = geometry.magnet_rings()
    mag = region == MAGNET
    if magnets:
        dirs = np.array([ring.direction for ring in rings])
        brr[mag] = materials.remanence * dirs[index[mag], 0]
        brz[mag] = materials.remanence * dirs[index[mag], 1]
    area = _areas(points, tri)
    coil = region == COIL
    current = np.zeros(tri.shape[1])
    if ampere_turns:
        for k, sign in enumerate(geometry.coil_polarity()):
            sel = coil & (index == k)
            current[sel] = sign * ampere_turns / area[sel].sum()  # J = s_k N I / A_k [A/m^2]
    fields = {"nu": basis0.interpolate(nu), "brr": basis0.interpolate(brr),
              "brz": basis0.interpolate(brz), "j": basis0.interpolate(current)}

    stiffness, source, integral, arkkio, energy = _forms()
    K = stiffness.assemble(basis, **fields)
    f = source.assemble(basis, **fields)
    boundary = basis.get_dofs()
    psi = _solve_dirichlet(K, f, boundary)
    iterations = 0
    curve = materials.iron_curve
    if curve is not None:
        iron_field = basis0.interpolate((region == IRON).astype(float))
        psi, iterations, stored = _newton(basis, fields, iron_field, curve, f, psi, boundary,
                                          newton_tol, newton_max)
        coenergy = -2 * math.pi * (stored - float(f @ psi))
    else:
        coenergy = math.pi * float(f @ psi)

    ps = basis.interpolate(psi)
    per_elem = integral.elemental(basis, psi=ps)
    coil_flux = np.zeros(geometry.slots)
    for k in range(geometry.slots):
        sel = coil & (index == k)
        coil_flux[k] = 2 * math.pi * per_elem[sel].sum() / area[sel].sum()
    rm, ri = geometry.magnet_outer_radius, geometry.stator_inner_radius
    band = arkkio.elemental(basis, psi=ps)[region == BAND].sum()
    force = -2 * math.pi / (MU0 * (ri - rm)) * band
    per_energy = energy.elemental(basis, psi=ps, **fields)
    if curve is not None:  # the iron's stored energy from its curve, not nu |B|^2 / 2
        _, _, stored_form = _nonlinear_forms(curve)
        iron_energy = stored_form.elemental(basis, psi=ps, iron=iron_field, **fields)
        per_energy = np.where(region == IRON, 2 * iron_energy, per_energy)
    field_energy = math.pi * float(per_energy.sum())

    grad = ps.grad
    r = np.asarray(basis.global_coordinates())[0]
    bmag = np.hypot(grad[1] / r, grad[0] / r)
    if field_out is not None:
        field_out.update(points=points, triangles=tri, region=region, psi=psi[:points.shape[1]].copy())
    iron = region == IRON
    b_iron = float(bmag[iron].max()) if iron.any() else 0.0
    return PositionResult(position=float(x), coil_flux=coil_flux, force=float(force),
                          coenergy=coenergy, energy=field_energy, iron_b_max=b_iron,
                          dofs=int(basis.N), newton_iterations=iterations)


def _newton(basis, fields, iron_field, curve, f, psi, boundary, tol, max_steps):
    """Newton with backtracking for the nonlinear-iron field; returns (psi, steps, stored), where
    stored is the quadratic-or-curve part of Pi per unit 2 pi [J / (2 pi)] at the solution."""
    from scipy.sparse.linalg import spsolve
    from skfem import condense

    from ..errors import SimulationError

    tangent, internal, stored_form = _nonlinear_forms(curve)
    interior = basis.complement_dofs(boundary)
    scale = max(float(np.linalg.norm(f[interior])), 1e-30)

    def residual(p):
        w = {"psi": basis.interpolate(p), "iron": iron_field, **fields}
        return internal.assemble(basis, **w) - f, w

    res, w = residual(psi)
    norm = float(np.linalg.norm(res[interior]))
    steps = 0
    while norm > tol * scale:
        if steps >= max_steps:
            raise SimulationError(f"nonlinear iron: Newton did not converge in {max_steps} steps "
                                  f"(residual {norm / scale:.3g} of the source, accepted <= {tol:g})")
        J = tangent.assemble(basis, **w)
        A, b, _, inner = condense(J, -res, D=boundary)  # noqa: N806
        step = np.zeros_like(psi)
        step[inner] = spsolve(A.tocsc(), b)
        alpha = 1.0
        while True:
            trial = psi + alpha * step
            res_t, w_t = residual(trial)
            norm_t = float(np.linalg.norm(res_t[interior]))
            if norm_t < norm or alpha < 1e-3:
                break
            alpha /= 2
        psi, res, w, norm = trial, res_t, w_t, norm_t
        steps += 1
    stored = float(stored_form.assemble(basis, **w))
    return psi, steps, stored


def winding_inductance(geometry: GeneratorGeometry, turns: float, *, x: float = 0.0,
                       materials: Materials | None = None, mesh: MeshSettings | None = None,
                       current: float = 1.0) -> dict[str, float]:
    """Self-inductance L_g [H] of the series winding (``turns`` per coil), mover at x [m].

    Magnets off, a current ``current`` [A] in the winding: L = Lambda / I with
    Lambda = N sum_k s_k phi_k (flux linkage), and L = 2 W / I^2 from the field energy W (the
    energy method; for linear iron the two agree up to rounding, since W = I Lambda / 2 exactly for
    the Galerkin solution). With nonlinear iron this is the unsaturated (magnets-off) inductance.
    Returns ``inductance`` (flux method) and ``inductance_energy`` [H], ``position`` [m],
    ``turns``, ``current`` [A].
    """
    result = solve_position(geometry, x, materials=materials, mesh=mesh,
                            ampere_turns=turns * current, magnets=False)
    linkage = turns * float(result.coil_flux @ np.array(geometry.coil_polarity(), dtype=float))
    return {"inductance": linkage / current, "inductance_energy": 2 * result.energy / current ** 2,
            "position": float(x), "turns": float(turns), "current": float(current)}


def _solve_dirichlet(K, f, boundary) -> np.ndarray:
    """Solve K psi = f with psi = 0 on `boundary`: SuperLU with its default COLAMD ordering,
    which measured fastest here (the MMD orderings were 2-6x slower)."""
    from scipy.sparse.linalg import spsolve
    from skfem import condense

    psi = np.zeros(K.shape[0])
    A, b, _, interior = condense(K, f, D=boundary)  # noqa: N806
    psi[interior] = spsolve(A.tocsc(), b)
    return psi


def _areas(points: np.ndarray, tri: np.ndarray) -> np.ndarray:
    p0, p1, p2 = (points[:, tri[i]] for i in range(3))
    return 0.5 * np.abs((p1[0] - p0[0]) * (p2[1] - p0[1]) - (p1[1] - p0[1]) * (p2[0] - p0[0]))
