"""A design probe, print only: each pair's geometry stored once per step.

The density pass writes each pair's offset x_ij and gradient factor W'(r)/r into four
arrays, and the fused pressure + artificial viscosity pass reads them instead of gathering
x_j and evaluating the kernel again. Timed against the shipped two passes at a restored
state, in one process, the two variants called in alternation (medians), at 1 and 2
threads, with the densities and forces compared. Also printed: the share of water-wall
pairs in the lists (an upper bound on what a treatment that took static walls out of the
pair loops could save). Session 13: 0.68x (slower) on duck_stream at t = 2.5 s; walls
19.5% of the pairs (``benchmarks/README.md``).

    sphsolid run scenes/duck_stream.toml --out /tmp/st --set simulation.end_time=2.5
    python benchmarks/stored_geometry.py scenes/duck_stream.toml /tmp/st
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sphsolid.kernels import _R_EPS, PAIR_FASTMATH, dw, w
from sphsolid.physics.boundary_akinci2012 import neighbour_velocity
from sphsolid.physics.density import NUMBER_DENSITY, _density_rows
from sphsolid.physics.pressure_av_fused import _fused_rows


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def density_storing(model, kid, gkid, H, nb, x, mass, rest_density, volume, start, index,
                    blocks, density, ex_, ey_, ez_, g_):
    """``physics.density._density_rows``, also writing x_ij and W'/r per list entry."""
    standard = model != NUMBER_DENSITY
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            i = nb + q
            s_dyn = 0.0
            s_wall = 0.0
            xi = x[i, 0]
            yi = x[i, 1]
            zi = x[i, 2]
            for k in range(start[q], start[q + 1]):
                j = np.uint32(index[k])
                ex = xi - x[j, 0]
                ey = yi - x[j, 1]
                ez = zi - x[j, 2]
                r = math.sqrt(ex * ex + ey * ey + ez * ez)
                wij = w(kid, r, H)
                near = r < _R_EPS * H
                g = dw(gkid, r, H) / (H if near else r)
                g_[k] = 0.0 if near else g
                ex_[k] = ex
                ey_[k] = ey
                ez_[k] = ez
                wall = j < nb
                vj = volume[j]
                mj = mass[j]
                s_wall += vj * wij if wall else 0.0
                dyn = mj * wij if standard else wij
                s_dyn += 0.0 if wall else dyn
            if model == NUMBER_DENSITY:
                rho = mass[i] * s_dyn + rest_density[i] * s_wall
            else:
                rho = s_dyn + rest_density[i] * s_wall
            density[i] = rho
            volume[i] = mass[i] / rho


@njit(cache=True, parallel=True, fastmath=PAIR_FASTMATH)
def fused_from_stored(H, alpha, c, nb, v, mass, density, rest_density, volume, pressure,
                      start, index, blocks, ex_, ey_, ez_, g_, force):
    """``physics.pressure_av_fused._fused_rows`` with x_ij and W'/r read, not computed."""
    h = 0.5 * H
    eps = 0.01 * h * h
    nu0 = 2.0 * alpha * h * c
    for blk in prange(blocks.shape[0] - 1):
        for q in range(blocks[blk], blocks[blk + 1]):
            i = nb + q
            px = 0.0
            py = 0.0
            pz = 0.0
            ax = 0.0
            ay = 0.0
            az = 0.0
            pi = pressure[i]
            vi0 = v[i, 0]
            vi1 = v[i, 1]
            vi2 = v[i, 2]
            rhoi = density[i]
            rho0i = rest_density[i]
            for k in range(start[q], start[q + 1]):
                j = np.uint32(index[k])
                ex = ex_[k]
                ey = ey_[k]
                ez = ez_[k]
                g = g_[k]
                wall = j < nb
                mj = mass[j]
                rhoj = density[j]
                vj = volume[j]
                mj = rho0i * vj if wall else mj
                rhoj = rho0i if wall else rhoj
                a = rhoi + rhoj
                b = ex * ex + ey * ey + ez * ez + eps
                pj = pressure[j]
                pj = pi if wall else pj
                sp = vj * (pi + pj) * g
                px += sp * ex
                py += sp * ey
                pz += sp * ez
                wx, wy, wz = neighbour_velocity(j, nb, v)
                vx = (vi0 - wx) * ex + (vi1 - wy) * ey + (vi2 - wz) * ez
                sv = mj * (-(nu0 / a) * vx / b) * g
                sv = sv if vx < 0.0 else 0.0
                ax += sv * ex
                ay += sv * ey
                az += sv * ez
            vi = volume[i]
            force[i, 0] -= vi * px
            force[i, 1] -= vi * py
            force[i, 2] -= vi * pz
            mi = mass[i]
            force[i, 0] -= mi * ax
            force[i, 1] -= mi * ay
            force[i, 2] -= mi * az


def variants(model, kid, gkid, H, alpha, c, nb, x, v, mass, rest_density, volume, pressure,
             start, index, blocks):
    """(shipped, stored): two callables that each compute density + pressure and artificial
    viscosity into their own arrays; each returns (density, force)."""
    m = int(start[-1])
    n = x.shape[0]
    geo = [np.empty(m) for _ in range(4)]
    out = {}
    for name in ("shipped", "stored"):
        out[name] = (np.empty(n), volume.copy(), np.zeros((n, 3)))

    def shipped():
        rho, vol, f = out["shipped"]
        f[:] = 0.0
        _density_rows(model, kid, H, nb, x, mass, rest_density, vol, start, index, blocks, rho)
        _fused_rows(gkid, H, alpha, c, nb, x, v, mass, rho, rest_density, vol, pressure,
                    start, index, blocks, f)
        return rho, f

    def stored():
        rho, vol, f = out["stored"]
        f[:] = 0.0
        density_storing(model, kid, gkid, H, nb, x, mass, rest_density, vol, start, index,
                        blocks, rho, *geo)
        fused_from_stored(H, alpha, c, nb, v, mass, rho, rest_density, vol, pressure, start,
                          index, blocks, *geo, f)
        return rho, f

    return shipped, stored


def main(argv=None) -> int:
    import numba

    from _common import alternating_medians
    from restored_ab import held_probe_state

    args, sim = held_probe_state(__doc__, argv, 41)
    s = sim.state
    nb = s.n_boundary
    fused = next(p for p in sim.passes if p.name == "pressure_and_artificial_viscosity")
    dens = next(p for p in sim.passes if p.name == "density")
    pairs = int(sim.start[-1])
    walls = int((sim.index[:pairs] < nb).sum())
    print(f"{args.scene}: {pairs} pairs, {walls} with a wall particle ({walls / pairs:.1%})")
    shipped, stored = variants(dens.model, sim.kernels.value, sim.kernels.gradient, sim.H,
                               fused.av.alpha, fused.av.c, nb, s.x, s.v, s.mass,
                               s.rest_density, s.volume, s.pressure, sim.start, sim.index,
                               sim.blocks)
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        a, b = alternating_medians(shipped, stored, args.repeats)
        rho_a, f_a = shipped()
        rho_b, f_b = stored()
        print(f"  {threads} thread(s): density + pressure/AV shipped {a * 1e3:.3f} ms, stored "
              f"{b * 1e3:.3f} ms, shipped / stored {a / b:.3f}; density differs by "
              f"{np.abs(rho_a - rho_b)[nb:].max() / rho_a[nb:].max():.1e}, force by "
              f"{np.abs(f_a - f_b)[nb:].max() / np.abs(f_a[nb:]).max():.1e} (relative)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
