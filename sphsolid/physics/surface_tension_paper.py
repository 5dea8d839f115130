"""Surface tension, the paper's model: §3.3, Eqs. (9)-(12) (after Adami, Hu & Adams 2010,
"A new surface-tension formulation for multi-phase SPH using a reproducing divergence
approximation", JCP 229:5011).

Four steps per time step, each a loop over the neighbour lists (the curvature's two with
``normal_smoothing``, then ``curvature_smoothing``: four or five loops in all):

1. **Colour gradient**, Eq. (10), density-weighted. For particle i in phase k,

       grad C_i = (1/V_i) sum_j (V_i^2 + V_j^2) Ct_ij grad_i W_ij .

   The paper's colour, Eq. (9), is 1 on neighbours of *another* phase and 0 on its own,
   with the weight ``rho_i/(rho_i + rho_j)``. That form vanishes at a free surface (there
   are no air particles to be "another phase"), so on its own it gives water no surface
   tension against air (``tests/unit/test_surface_tension.py`` shows it is 0 on a free
   surface; docs/physics.md (Surface tension)). We therefore use the *own-phase* colour
   (1 on i's phase, 0 on other phases and on empty space), which carries the whole delta
   function at a free surface, and split the gradient exactly into

       grad C_i = G_free,i + sum_k G_k,i ,
       G_free,i = (1/V_i) sum_{all j} (V_i^2 + V_j^2) grad_i W_ij                 (empty space)
       G_k,i    = -(1/V_i) sum_{j in k} (V_i^2 + V_j^2) rho_i/(rho_i+rho_j) grad_i W_ij   (Eq. 10)

   ``G_k`` is the paper's Eq. (10) with its sign flipped so that every part points into
   i's own phase (grad_i W_ij points from i toward j). The split lets each interface carry
   its own coefficient: ``sigma_i,air`` (the material's ``surface_tension``) on G_free and
   ``sigma_ik`` (a ``[[physics.surface_tension.pairs]]`` entry) on G_k. Walls count as
   particles in G_free and are never a phase of their own. The model sets no contact
   angle (neither does the paper): a solid's own ``surface_tension`` acts on the solid's
   particles only, and a water-solid pair coefficient makes water bead without giving
   Young's angle. Measured on a 7 mm sessile drop at R/d = 7
   (``tests/physics/test_validation_surface_tension.py``): sigma_pair = sigma/2 (Young: 120°)
   beads at an apparent 144°, and with no pair coefficient (Young: 90°) the drop's lowest
   layer spreads as a film under a round drop. At a density ratio of 1:10 the light
   side of an interface carries 1/11 of the delta function and the heavy side 10/11, so
   both get the same acceleration (the paper's "interfacial motion is mainly driven by the
   material with large rest density").

2. **Normals and reliability** from the own-phase sum alone (other phases treated as
   empty), ``G_own,i = (1/V_i) sum_{j in k or wall} (V_i^2 + V_j^2) grad_i W_ij``:
   ``n_i = -G_own,i / |G_own,i|`` (outward) where ``|G_own,i| h > normal_threshold``,
   elsewhere n_i = 0 and i is not reliable. It is parallel to grad C_i at a flat
   interface, but its size does not shrink with the density weight, so the light side of
   a 1:100 interface (which carries 1/101 of the delta) still gets a normal.
   *Deviation (reliability ramp):* a reliable particle has the weight
   ``omega_i = min(1, (|G_own,i| h - threshold) / threshold)`` (0 at the threshold, 1 at
   twice it) on its share of the delta, ``D_i = omega_i V_i |G_own,i|``, and on its terms in
   the sums of step 3. Adami's 0/1 flag switches whole lattice planes on at once when a
   drop released from the lattice stretches: at R/d = 10, about 150 particles became
   reliable within 5 ms, the P2 part of kappa R at the stretched poles jumped from 0.06
   to 0.71 (the shape's: 0.08) and the l = 2 mode lost 60% of its momentum in 10 ms.
   ``tests/unit/test_surface_tension.py`` shows the force is continuous across the threshold.

3. **Curvature**, the corrected divergence of n, Eqs. (11)-(12). The paper's Eq. (12)

       kappa_i = d sum_j phi_ij . grad_i W_ij V_j / sum_j x_ij . grad_i W_ij V_j

   (``reproducing_divergence``; phi = x gives exactly d = 3, truncated free surfaces
   included) replaces Eq. (11)'s matrix M = sum_j x_ij (x) grad_i W_ij V_j by tr(M)/d,
   which is right only where M is isotropic. The normals exist only in a band one to two
   particles thick, so M is nearly two-dimensional there and Eq. (12) overestimates the
   curvature by up to 3/2 (``tests/unit/test_surface_tension.py``, one-layer shell). We invert
   M in the tangent plane of n_i instead (n does not change along n, so the normal row
   carries no information):

       kappa_i = 2 sum_j phi_ij . grad_i W_ij V_j / sum_j (|x_ij|^2 - (x_ij . n_i)^2) W'/r V_j,

   which equals Eq. (12) in an isotropic neighbourhood. ``phi_ij = n_i - n_j`` inside a
   phase and ``n_i + n_j`` across phases (the normals are opposite there), over moving
   neighbours j where both i and j have a normal (Adami's ``min(N_i, N_j)``), each term
   weighted by omega_j. A drop of radius R has kappa = +2/R. With ``curvature_smoothing``
   (default) kappa is then Shepard-averaged over i's neighbours with a normal in its
   phase, which damps the particle-scale scatter of kappa (a deviation too; Eq. 12 is
   pointwise). *Deviation (``normal_smoothing``, default on):* the divergence is taken of
   the Shepard-averaged normals ``normalise(sum_j omega_j V_j W_ij n_j)`` (i's reliable
   same-phase neighbours and i), not of n itself. A moving free surface is rough at the
   particle scale and Eq. (12) reads that roughness as curvature: in the l = 2 drop the
   mean kappa rose from 1.1 to 1.5-2.8 x 2/R and its l = 2 part took the wrong sign;
   with the averaged normals it stays within 1.05-1.35 x 2/R
   (``tests/unit/test_surface_tension.py``, jittered sphere). One more loop over the
   neighbour lists.

4. **Force** (CSF, Eq. (8) with the paper's gradient). The paper's ``F_i = V_i kappa_i S_i``
   with ``S_i = sigma_air G_free + sum_k sigma_ik G_k`` (inward) makes each particle carry
   a fixed share V_i |S_i| of the surface delta function however spread or bunched its
   layer is, so the force follows the packing of the outer particles, not the shape
   (the l = 2 check, ``tests/physics/test_validation_surface_tension.py``: at R/d = 10 a purely
   radial l = 2 displacement of a relaxed sphere gave a generalised force of
   +0.23..+0.75 K eps, the wrong sign, and a purely tangential one, which leaves the
   sphere a sphere, -0.75..-1.33 K eps; the drop's l = 2 mode grew until it broke up).
   sphsolid applies

       F_i = omega_i V_i kappa_i (1 + kappa_i delta / 2)^2 (S_i . n_i) n_i / Lambda_i ,

   three deviations, each at its factor:

   * ``/ Lambda_i`` (area normalisation): ``Lambda_i = sum_j D_j W2(t_ij)``, over i's
     reliable own-phase neighbours and i, with W2 the 2D cubic spline (support H) and
     t_ij the distance in the tangent plane of n_i, is the delta per unit area of
     interface around i (0.92 on a flat lattice, 1 when exact), so A_i = D_i / Lambda_i
     is the area i stands for and sum_i A_i over a patch is its area whatever the
     packing. Radial / tangential generalised force on the relaxed sphere (all of step
     4): -0.87..-0.90 / -0.04..0.00 K eps (``tests/unit/test_surface_tension.py``: a patch's
     area from a regular, a bunched and a spread top layer;
     ``tests/physics/test_validation_surface_tension.py``: the relaxed sphere).
   * ``(S_i . n_i) n_i`` (along the normal): the paper's S_i tilts toward denser parts of
     the layer (a tangential packing gradient tilts the colour gradient), and that
     tangential part pulls the outer particles into clusters: in the l = 2 drop the
     surface roughened until the mode grew (kinetic energy x 10 in 50 ms). Constant-sigma
     CSF is normal to the interface (Brackbill et al. 1992), so only the normal part is
     kept (``tests/unit/test_surface_tension.py``, jittered sphere).
   * ``(1 + kappa_i delta / 2)^2`` (interface area): Lambda_i measures area on the layer
     of the particle centres, which lies about half a spacing inside the interface (the
     outer particles' volumes reach beyond their centres), and the parallel interface
     delta further out has (1 + kappa delta / 2)^2 times the area (a sphere:
     ((r + delta)/r)^2). ``delta = _INTERFACE_OFFSET V_i^(1/3)`` with
     ``_INTERFACE_OFFSET = 0.3``, a fitted constant: the reliable particles of a relaxed
     drop (R/d = 10) sit 0.8 d inside its volume radius and a lattice sphere's 0.6 d, so
     the particles fix delta no better than 0.3-0.8 d; 0.3 keeps the lattice spheroids'
     surface-energy test (``tests/unit/test_surface_tension.py``, within 20%) passing on
     staircase surfaces (0.4 gives +22.5% at s = -0.1). Rayleigh period at R/d = 10 (the
     validation test): -0.6% (delta = 0.3 d), -2.5% (0.4 d), -4.5% (0.5 d). Without the
     factor (and without the reliability ramp) the relaxed sphere's radial l = 2 force
     is -0.78 K eps and the period from it +16%.

   A drop is pushed inward and its pressure rises by 2 sigma / R (Young-Laplace). For a
   single coefficient this is ``a = -sigma kappa |grad C| n_out / rho``
   (docs/physics.md (Surface tension))
   with |grad C| V_i replaced by the area A_i (1 + kappa delta / 2)^2.

Guards for sparse neighbourhoods: an isolated particle or coincident pair has
grad W = 0, so |grad C| = 0 and no normal; a curvature denominator above
``-_DEN_MIN`` (a particle with almost no reliable neighbours: a full one gives -3)
gives kappa = 0 instead of 0/0. In the force (``_force_factor``) Lambda is at least
``_LAMBDA_MIN`` = 0.5 (a delta that sparse is no resolved interface, and is not enlarged
more than twice), |kappa| at most that of a one-particle droplet, 3.22 / V^(1/3), and
1 + kappa delta / 2 within [0.5, 1.5]. None of them acted on the R/d = 10 drops measured
(the lattice sphere, the relaxed one, the l = 2 drop at 0.05 and 0.12 s: Lambda 0.81-2.37,
|kappa| d at most 0.6); the three-particle droplet needs them.
No division by zero can happen anywhere.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..kernels import PAIR_FASTMATH, grad_factor, w
from .effect import Buffers, Effect, Pass

#: |sum_j x_ij . grad W_ij V_j| below which the curvature is set to 0 (full neighbourhood: 3)
_DEN_MIN = 1e-3
#: smallest delta density per unit area Lambda that step 4 divides by (a resolved surface:
#: 0.9-1.2); below it the delta is too sparse to be an interface and is not enlarged further
_LAMBDA_MIN = 0.5
#: how far beyond the particle layer the interface lies, in particle spacings V^(1/3)
_INTERFACE_OFFSET = 0.3


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def colour_gradient(kid, H, h, threshold, nb, x, volume, density, phase, sigma_air, sigma_pair,
                    start, index, grad_c, stress_dir, normal, reliable, weight, delta):
    """Steps 1 and 2 for every moving particle ``i >= nb``.

    Writes ``grad_c`` (own-phase colour gradient, inward, 1/m), ``stress_dir`` (the
    coefficient-weighted gradient S_i, N/m^2), ``normal`` (outward unit normal or 0),
    ``reliable`` (1 where a normal exists), ``weight`` (omega_i, rising from 0 at the
    threshold to 1 at twice it) and ``delta`` (D_i = omega_i V_i |G_own,i| [m^2], i's
    share of the surface delta function before step 4's area normalisation; 0 where i is
    not reliable).
    """
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        vi = volume[i]
        pi = phase[i]
        rhoi = density[i]
        fx = 0.0  # G_free
        fy = 0.0
        fz = 0.0
        kx = 0.0  # sum_k G_k
        ky = 0.0
        kz = 0.0
        sx = 0.0  # sum_k sigma_ik G_k
        sy = 0.0
        sz = 0.0
        ox = 0.0  # own phase and walls only: the normal's direction and reliability
        oy = 0.0
        oz = 0.0
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        for kk in range(start[q], start[q + 1]):
            # every pair, then selects (no branch, so the loop vectorizes: PAIR_FASTMATH);
            # i itself has g = 0 and adds nothing
            j = np.uint32(index[kk])  # unsigned: see kernels.py
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            vj = volume[j]
            a = (vi * vi + vj * vj) / vi * g
            fx += a * ex
            fy += a * ey
            fz += a * ez
            pj = phase[j]
            own = (j < nb) | (pj == pi)  # own phase and walls
            ao = a if own else 0.0
            ox += ao * ex
            oy += ao * ey
            oz += ao * ez
            b = a * rhoi / (rhoi + density[j])  # Eq. (10)'s density weight
            b = 0.0 if own else b
            kx -= b * ex
            ky -= b * ey
            kz -= b * ez
            sp = sigma_pair[pi, pi if own else pj]  # a valid phase in every lane
            sx -= sp * b * ex
            sy -= sp * b * ey
            sz -= sp * b * ez
        gx = fx + kx
        gy = fy + ky
        gz = fz + kz
        grad_c[i, 0] = gx
        grad_c[i, 1] = gy
        grad_c[i, 2] = gz
        sa = sigma_air[pi]
        stress_dir[i, 0] = sa * fx + sx
        stress_dir[i, 1] = sa * fy + sy
        stress_dir[i, 2] = sa * fz + sz
        mag = math.sqrt(ox * ox + oy * oy + oz * oz)
        if mag * h > threshold:
            normal[i, 0] = -ox / mag
            normal[i, 1] = -oy / mag
            normal[i, 2] = -oz / mag
            reliable[i] = 1
            om = (mag * h - threshold) / threshold if threshold > 0.0 else 1.0
            om = min(om, 1.0)
            weight[i] = om
            delta[i] = om * vi * mag
        else:
            normal[i, 0] = 0.0
            normal[i, 1] = 0.0
            normal[i, 2] = 0.0
            reliable[i] = 0
            weight[i] = 0.0
            delta[i] = 0.0


@njit(cache=True, inline="always")
def _divergence_sums(kid, H, nb, i, q, x, volume, phase, field, mask, start, index):
    """(numerator, denominator) of Eq. (12) for particle i: pairs with mask[i] and mask[j]
    (``curvature_force`` has the same loop with the tangent-plane denominator)."""
    num = 0.0
    den = 0.0
    pi = phase[i]
    nix = field[i, 0]
    niy = field[i, 1]
    niz = field[i, 2]
    for kk in range(start[q], start[q + 1]):
        j = index[kk]
        if j == i or j < nb or mask[j] == 0:
            continue
        ex = x[i, 0] - x[j, 0]
        ey = x[i, 1] - x[j, 1]
        ez = x[i, 2] - x[j, 2]
        g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H) * volume[j]
        if phase[j] == pi:
            px = nix - field[j, 0]
            py = niy - field[j, 1]
            pz = niz - field[j, 2]
        else:  # normals are opposite across an interface
            px = nix + field[j, 0]
            py = niy + field[j, 1]
            pz = niz + field[j, 2]
        num += g * (px * ex + py * ey + pz * ez)
        den += g * (ex * ex + ey * ey + ez * ez)
    return num, den


@njit(cache=True, parallel=True)
def reproducing_divergence(kid, H, nb, x, volume, phase, field, mask, start, index, out):
    """The paper's Eq. (12) as printed, applied to any vector field. The simulator does not
    call it: its curvature (``curvature_force``) inverts Eq. (11)'s matrix in the tangent
    plane instead (the module docstring, step 3). It is kept to show why:
    ``tests/unit/test_surface_tension.py`` measures Eq. (12)'s overestimate on a one-layer shell
    with it, and checks the reproducing property below.

    For ``field = x`` (one phase) this returns exactly 3 wherever it is defined: the
    numerator and denominator are then the same sum. Where the denominator is above
    ``-_DEN_MIN`` (almost no neighbours) the result is 0.
    """
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        if mask[i] == 0:
            out[i] = 0.0
            continue
        num, den = _divergence_sums(kid, H, nb, i, q, x, volume, phase, field, mask, start,
                                    index)
        out[i] = 3.0 * num / den if den < -_DEN_MIN else 0.0


@njit(cache=True, inline="always")
def _w2(t, H):
    """The cubic spline in 2D, support H: ``40/(7 pi H^2)`` times the 3D kernel's shape."""
    q = t / H  # both pieces, then selects (no branch in the pair loop), as kernels.w
    k = 40.0 / (7.0 * math.pi * H * H)
    u = 1.0 - q
    inner = k * (6.0 * q * q * q - 6.0 * q * q + 1.0)
    outer = 2.0 * k * u * u * u
    val = inner if q <= 0.5 else outer
    return val if t < H else 0.0


@njit(cache=True, inline="always")
def _force_factor(k, v, lam):
    """kappa (1 + kappa delta / 2)^2 / Lambda for the force of step 4, delta =
    ``_INTERFACE_OFFSET`` V^(1/3) = 0.3 V^(1/3) (how far beyond the particle layer the
    interface lies: a fitted constant, the module docstring's step 4). Guards for
    what particles cannot resolve: |kappa| at most that of a one-particle droplet,
    2 (4 pi / (3 V))^(1/3) = 3.22 / V^(1/3); 1 + kappa delta / 2 within [0.5, 1.5];
    Lambda at least ``_LAMBDA_MIN``."""
    c = v ** (1.0 / 3.0)
    kmax = 3.2240 / c
    k = min(max(k, -kmax), kmax)
    f = min(max(1.0 + 0.5 * _INTERFACE_OFFSET * k * c, 0.5), 1.5)
    return k * f * f / max(lam, _LAMBDA_MIN)


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def curvature_force(kid, H, nb, x, volume, phase, normal, reliable, weight, stress_dir, delta,
                    start, index, kappa, area_norm, force, apply=True):
    """Steps 3 and 4: curvature kappa_i [1/m], the delta density per unit area Lambda_i
    (``area_norm``, dimensionless) and ``force[i] += omega_i V_i kappa_i (1 + kappa_i
    delta / 2)^2 (S_i . n_i) n_i / Lambda_i`` (``_force_factor``; the module docstring's
    step 4).

    The curvature is Eq. (11)'s corrected divergence with the matrix inverted in the
    tangent plane of n_i (see the module docstring):
    ``kappa = 2 sum phi_ij . grad W V_j / sum (|x_ij|^2 - (x_ij . n_i)^2) W'/r V_j``.
    ``Lambda_i = sum_j D_j W2(t_ij)`` over i's reliable own-phase neighbours and i itself,
    t_ij the distance in i's tangent plane (step 4 of the module docstring).
    """
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        if reliable[i] == 0:
            kappa[i] = 0.0
            area_norm[i] = 0.0
            continue
        num = 0.0
        den = 0.0
        lam = delta[i] * _w2(0.0, H)
        pi = phase[i]
        nix = normal[i, 0]
        niy = normal[i, 1]
        niz = normal[i, 2]
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        H2 = H * H
        for kk in range(start[q], start[q + 1]):
            # every pair, then selects (no branch, so the loop vectorizes: PAIR_FASTMATH):
            # i itself, walls and neighbours without a normal weigh 0
            j = np.uint32(index[kk])  # unsigned: see kernels.py
            use = (j != i) & (j >= nb) & (reliable[j] != 0)
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            r2 = ex * ex + ey * ey + ez * ez
            g = grad_factor(kid, math.sqrt(r2), H) * volume[j] * weight[j]
            g = g if use else 0.0
            en = ex * nix + ey * niy + ez * niz
            same = phase[j] == pi
            sg = -1.0 if same else 1.0  # normals are opposite across an interface
            px = nix + sg * normal[j, 0]
            py = niy + sg * normal[j, 1]
            pz = niz + sg * normal[j, 2]
            dl = delta[j] * _w2(math.sqrt(max(r2 - en * en, 0.0)), H)
            lam += dl if use & same & (r2 < H2) else 0.0
            num += g * (px * ex + py * ey + pz * ez)
            den += g * (r2 - en * en)
        k = 2.0 * num / den if den < -_DEN_MIN else 0.0
        kappa[i] = k
        area_norm[i] = lam
        if apply:
            s = (weight[i] * volume[i] * _force_factor(k, volume[i], lam)
                 * (stress_dir[i, 0] * nix + stress_dir[i, 1] * niy + stress_dir[i, 2] * niz))
            force[i, 0] += s * nix
            force[i, 1] += s * niy
            force[i, 2] += s * niz


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def smoothed_normals(vkid, H, nb, x, volume, phase, reliable, weight, normal, start, index,
                     out):
    """``out[i] = normalise(sum_j V_j W_ij n_j)`` over i's reliable same-phase neighbours
    (i included): the normals the curvature is taken of with ``normal_smoothing``; 0
    where i is not reliable, ``normal[i]`` where the sum vanishes."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        if reliable[i] == 0:
            out[i, 0] = 0.0
            out[i, 1] = 0.0
            out[i, 2] = 0.0
            continue
        wv = w(vkid, 0.0, H) * volume[i] * weight[i]
        sx = wv * normal[i, 0]
        sy = wv * normal[i, 1]
        sz = wv * normal[i, 2]
        pi = phase[i]
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        for kk in range(start[q], start[q + 1]):
            # unsigned (see kernels.py); every pair, then a select (the loop vectorizes)
            j = np.uint32(index[kk])
            use = (j != i) & (j >= nb) & (reliable[j] != 0) & (phase[j] == pi)
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            wv = w(vkid, math.sqrt(ex * ex + ey * ey + ez * ez), H) * volume[j] * weight[j]
            wv = wv if use else 0.0
            sx += wv * normal[j, 0]
            sy += wv * normal[j, 1]
            sz += wv * normal[j, 2]
        mag = math.sqrt(sx * sx + sy * sy + sz * sz)
        if mag > 0.0:
            out[i, 0] = sx / mag
            out[i, 1] = sy / mag
            out[i, 2] = sz / mag
        else:
            out[i, 0] = normal[i, 0]
            out[i, 1] = normal[i, 1]
            out[i, 2] = normal[i, 2]


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def smoothed_curvature_force(vkid, H, nb, x, volume, phase, reliable, weight, kappa, normal,
                             stress_dir, area_norm, start, index, kappa_s, force):
    """Shepard average of kappa over i's reliable same-phase neighbours (i included), then
    the force of ``curvature_force`` with kappa_s,i in place of kappa_i: ``force[i] +=
    omega_i V_i kappa_s,i (1 + kappa_s,i delta / 2)^2 (S_i . n_i) n_i / Lambda_i``
    (``area_norm`` from ``curvature_force``)."""
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        if reliable[i] == 0:
            kappa_s[i] = 0.0
            continue
        num = 0.0
        den = 0.0
        pi = phase[i]
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        for kk in range(start[q], start[q + 1]):
            # unsigned (see kernels.py); every pair (i included), then a select (the loop
            # vectorizes)
            j = np.uint32(index[kk])
            use = (j >= nb) & (reliable[j] != 0) & (phase[j] == pi)
            ex = xi - x[j, 0]
            ey = yi - x[j, 1]
            ez = zi - x[j, 2]
            wv = w(vkid, math.sqrt(ex * ex + ey * ey + ez * ez), H) * volume[j] * weight[j]
            wv = wv if use else 0.0
            num += wv * kappa[j]
            den += wv
        k = num / den if den > 0.0 else 0.0
        kappa_s[i] = k
        nx = normal[i, 0]
        ny = normal[i, 1]
        nz = normal[i, 2]
        s = (weight[i] * volume[i] * _force_factor(k, volume[i], area_norm[i])
             * (stress_dir[i, 0] * nx + stress_dir[i, 1] * ny + stress_dir[i, 2] * nz))
        force[i, 0] += s * nx
        force[i, 1] += s * ny
        force[i, 2] += s * nz


@njit(cache=True, parallel=True)
def difference_form_gradient(kid, H, nb, x, volume, density, phase, start, index, out):
    """The paper's Eq. (9)-(10) exactly as printed (colour 1 on *other* phases only).

    Kept for the test that shows why sphsolid does not use it alone: it is identically 0
    at a free surface without air particles.
    """
    n = x.shape[0]
    for q in prange(n - nb):
        i = nb + q
        vi = volume[i]
        gx = 0.0
        gy = 0.0
        gz = 0.0
        for kk in range(start[q], start[q + 1]):
            j = np.uint32(index[kk])  # unsigned: see kernels.py
            if j == i or j < nb or phase[j] == phase[i]:
                continue
            ex = x[i, 0] - x[j, 0]
            ey = x[i, 1] - x[j, 1]
            ez = x[i, 2] - x[j, 2]
            g = grad_factor(kid, math.sqrt(ex * ex + ey * ey + ez * ez), H)
            vj = volume[j]
            b = (vi * vi + vj * vj) / vi * density[i] / (density[i] + density[j]) * g
            gx += b * ex
            gy += b * ey
            gz += b * ez
        out[i, 0] = gx
        out[i, 1] = gy
        out[i, 2] = gz


@njit(cache=True, parallel=True)
def colour_volume(nb, volume, mass, rest_density, out):
    """V_i for the colour sums: ``min(m_i / rho_i, m_i / rho0_i)`` (walls: their own V_b).

    A deviation from Eq. (10)'s V = m/rho: at a free surface the density sum is
    truncated, so m/rho inflates the volumes of the outer layers (up to ~2x), the colour
    field overshoots 1 one to two spacings inside, and the normals of those layers point
    inward (``tests/unit/test_surface_tension.py`` measures it). Capping at the rest volume
    keeps C <= 1 and the gradient pointing inward everywhere.
    """
    n = volume.shape[0]
    for i in prange(n):
        if i < nb:
            out[i] = volume[i]
        else:
            out[i] = min(volume[i], mass[i] / rest_density[i])


def capillary_time_step(factor: float, rho_min: float, h: float, sigma_max: float) -> float:
    """Brackbill, Kothe & Zemach 1992: dt <= factor sqrt(rho h^3 / (2 pi sigma)).

    docs/physics.md (Time step): PySPH's factor 0.25 by default.
    """
    if sigma_max <= 0.0:
        return math.inf
    return factor * math.sqrt(rho_min * h ** 3 / (2.0 * math.pi * sigma_max))


def coefficient_tables(materials, pairs):
    """``sigma_air[k]`` and the symmetric ``sigma_pair[k, l]`` [N/m] by material index."""
    names = [m.name for m in materials]
    sigma_air = np.array([m.surface_tension for m in materials], dtype=np.float64)
    sigma_pair = np.zeros((len(names), len(names)), dtype=np.float64)
    for p in pairs:
        a, b = names.index(p.materials[0]), names.index(p.materials[1])
        sigma_pair[a, b] = sigma_pair[b, a] = p.coefficient
    return sigma_air, sigma_pair


def capillary_limit(scene, asm):
    """``(sigma_air, sigma_pair, dt)``: the scene's coefficient tables and the capillary
    time step of the lightest material that has a tension."""
    st = scene.physics.surface_tension
    sigma_air, sigma_pair = coefficient_tables(scene.materials, st.pairs)
    involved = [m.density for k, m in enumerate(scene.materials)
                if sigma_air[k] > 0.0 or sigma_pair[k].max() > 0.0]
    sigma_max = max(float(sigma_air.max()), float(sigma_pair.max()))
    dt_cap = capillary_time_step(scene.simulation.time_step.capillary_factor, min(involved),
                                 asm.h, sigma_max)
    return sigma_air, sigma_pair, dt_cap


class SurfaceTensionPaper(Pass):
    """Paper Eqs. (9)-(12): colour gradient and normals (this pass), then curvature and force."""

    name = "surface_normal"

    def __init__(self, sigma_air, sigma_pair, threshold: float, capillary_dt: float):
        self.sigma_air = np.asarray(sigma_air, dtype=np.float64)
        self.sigma_pair = np.asarray(sigma_pair, dtype=np.float64)
        self.threshold = float(threshold)
        self.capillary_dt = float(capillary_dt)
        self.buf = Buffers(grad_c=(3,), stress_dir=(3,), normal=(3,), reliable=(),
                           kappa=(), vol=(), delta=(), area_norm=(), normal_s=(3,), weight=())
        self.normal_smoothing = False  # set by SurfaceCurvature

    def run(self, ctx):
        s = ctx.state
        b = self.buf.views(s)
        colour_volume(s.n_boundary, s.volume, s.mass, s.rest_density, b.vol)
        colour_gradient(ctx.kernels.gradient, ctx.H, ctx.h, self.threshold, s.n_boundary, s.x,
                        b.vol, s.density, s.phase, self.sigma_air, self.sigma_pair,
                        ctx.start, ctx.index, b.grad_c, b.stress_dir, b.normal, b.reliable,
                        b.weight, b.delta)

    def dt_limits(self, ctx, v_max, a_max):
        return (("capillary", self.capillary_dt),)

    def frame_fields(self, ctx):
        s = ctx.state
        b = self.buf.views(s)
        normal = b.normal_s if self.normal_smoothing else b.normal
        m = s.moving
        return {"normal": normal[m].astype(np.float32),
                "curvature": b.kappa[m].astype(np.float32)}


class SurfaceCurvature(Pass):
    """Eq. (12): reproducing-divergence curvature of the normals, and the CSF force."""

    name = "surface_curvature"

    def __init__(self, normals: SurfaceTensionPaper, smoothing: bool, normal_smoothing: bool):
        self.normals = normals
        self.smoothing = bool(smoothing)
        self.normal_smoothing = normals.normal_smoothing = bool(normal_smoothing)
        self.buf = Buffers(kappa_raw=())

    def run(self, ctx):
        s = ctx.state
        b = self.normals.buf.views(s)
        normal = b.normal
        if self.normal_smoothing:
            smoothed_normals(ctx.kernels.value, ctx.H, s.n_boundary, s.x, b.vol, s.phase,
                             b.reliable, b.weight, b.normal, ctx.start, ctx.index, b.normal_s)
            normal = b.normal_s
        if not self.smoothing:
            curvature_force(ctx.kernels.gradient, ctx.H, s.n_boundary, s.x, b.vol, s.phase,
                            normal, b.reliable, b.weight, b.stress_dir, b.delta, ctx.start,
                            ctx.index, b.kappa, b.area_norm, s.force)
            return
        raw = self.buf.views(s).kappa_raw
        curvature_force(ctx.kernels.gradient, ctx.H, s.n_boundary, s.x, b.vol, s.phase,
                        normal, b.reliable, b.weight, b.stress_dir, b.delta, ctx.start,
                        ctx.index, raw, b.area_norm, s.force, False)
        smoothed_curvature_force(ctx.kernels.value, ctx.H, s.n_boundary, s.x, b.vol, s.phase,
                                 b.reliable, b.weight, raw, normal, b.stress_dir, b.area_norm,
                                 ctx.start, ctx.index, b.kappa, s.force)


def build(scene, asm, earlier):
    st = scene.physics.surface_tension
    sigma_air, sigma_pair, dt_cap = capillary_limit(scene, asm)
    normals = SurfaceTensionPaper(sigma_air, sigma_pair, st.normal_threshold, dt_cap)
    return [normals, SurfaceCurvature(normals, st.curvature_smoothing, st.normal_smoothing)]


EFFECT = Effect(
    "surface_tension_paper", passes={"surface_normal": "forces", "surface_curvature": "forces"},
    table="physics.surface_tension",
    when=lambda scene, asm: scene.physics.surface_tension.model == "paper_eq10",
    build=build, requires=("density",),
    reads=("x", "volume", "mass", "rest_density", "density", "phase"), writes=("force",),
    context_reads=("start", "index"), doc="the paper's surface tension, Eqs. (9)-(12)")
