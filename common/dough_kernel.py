"""The dough's per-tick physics, compiled: the pin's contact force and the dough's flow.

One call per tick (:func:`dough_step`) over the cells under the pin. The dough is a grid of
rest thicknesses h[i, j] (slices i across the pin's axis, cells j along the stroke) on the
table; each cell is a Winkler column, elastic and then visco-plastic (Bingham, Perzyna
overstress), and the pressure on the pin acts normal to its surface. What a column loses to
plastic flow moves, within its slice, to the bow ahead of the pin and to the sheet's free end
behind it, so the dough's volume is conserved to rounding. See :mod:`common.dough`.
"""

from __future__ import annotations

import math

from common.jit import kernel

# geo: the grid and the material, packed once by Dough (indices below)
X0, Y0, DX, DY, Z_TABLE, RADIUS, LENGTH, MODULUS, YIELD, VISCOSITY, HARDENING, H_REF = range(12)
FRICTION, V_EPS, H_MIN, RETARDATION = 12, 13, 14, 15
GEO_SIZE = 16
# out: what the pin feels and how the dough behaves under it
FX, FY, FZ, X_COP, SINKAGE, CONTACT, PHI, GAP, YIELDED, FLOWED = range(10)
OUT_SIZE = 10


@kernel("f8(f8, f8, f8)")
def _surface(u, radius, zc):
    """Height of the pin's lower surface at a distance ``u`` from its axis (its vertical
    tangent beyond the radius)."""
    s = radius * radius - u * u
    return zc - math.sqrt(s) if s > 0.0 else zc


@kernel("void(f8[:, ::1], i8, f8, i8, i8, i8)")
def _deposit(h, i, volume, edge, direction, n):
    """Spread the height-volume ``volume`` (m) over the ``n`` cells of slice ``i`` beyond
    ``edge`` in ``direction``; the grid's last cell takes what would leave it."""
    ny = h.shape[1]
    share = volume / n
    for k in range(1, n + 1):
        j = min(max(edge + direction * k, 0), ny - 1)
        h[i, j] += share


@kernel("void(f8[:, ::1], i8, f8, i8, i8, i8, f8, f8, f8)")
def _transport(h, i, lost, j_back, j_front, direction, gap, dy, h_min):
    """Move the height-volume ``lost`` (m) of slice ``i`` out from under the pin.

    The share φ = a/(a + g) goes to the bow just ahead of the contact (a the front contact
    length, g the gap under the pin: squeezing dough back under the pin through the gap needs
    a pressure growing like a/g, so as the gap closes all of it goes ahead); the rest extends
    the sheet at its free end behind the pin, at the thickness of the sheet leaving the pin.
    A pin pressing without moving along the stroke sends half to each side.
    """
    ny = h.shape[1]
    if direction == 0:
        n = max((j_front - j_back + 1) // 2, 1)
        _deposit(h, i, 0.5 * lost, j_back, -1, n)
        _deposit(h, i, 0.5 * lost, j_front, 1, n)
        return
    lead = j_front if direction > 0 else j_back
    tail = j_back if direction > 0 else j_front
    a = (0.5 * abs(lead - tail) + 0.5) * dy
    phi = a / (a + gap)
    _deposit(h, i, phi * lost, lead, direction, max(int(math.ceil(a / dy)), 1))
    sheet = max(h[i, tail], 10.0 * h_min)  # the rolled sheet leaving the pin
    rest = (1.0 - phi) * lost
    j = tail
    while rest > 0.0 and 0 <= j < ny:
        if h[i, j] < 0.5 * sheet:  # past the sheet's free end
            add = min(rest, sheet - h[i, j])
            h[i, j] += add
            rest -= add
        j -= direction
    if rest > 0.0:
        _deposit(h, i, rest, tail, -direction, 1)


@kernel("UniTuple(i8, 2)(f8, f8, f8, f8, i8)")
def _cells(lo, hi, origin, size, n):
    """The first and last cell of a row of ``n`` (from ``origin``, ``size`` wide) that
    [lo, hi] touches."""
    return max(int(math.floor((lo - origin) / size)), 0), min(
        int(math.ceil((hi - origin) / size)), n - 1
    )


@kernel("UniTuple(f8, 2)(f8, f8, f8, f8[::1], f8)")
def _column(hj, c, rate, geo, dt):
    """A column of rest thickness ``hj`` squeezed to ``c`` by the pin, ``c`` changing at
    ``rate`` (m/s): its pressure and this step's plastic strain. Trial strain ε = (h − c)/h;
    overstress flow Δε_p = dt (E ε − σ_y)/(η + E dt) (backward Euler of
    η ε̇_p = E(ε − ε_p) − σ_y); p = E (ε − Δε_p), and below yield p = E (ε + τ_r ε̇) with
    ε̇ = −ċ/h (viscoelastic, never pulling)."""
    modulus, sigma0, m_hard = geo[MODULUS], geo[YIELD], geo[HARDENING]
    eps = (hj - c) / hj
    sigma_y = sigma0 if m_hard == 0.0 else sigma0 * (geo[H_REF] / hj) ** m_hard
    over = modulus * eps - sigma_y
    d_eps = dt * over / (geo[VISCOSITY] + modulus * dt) if over > 0.0 else 0.0
    p = modulus * (eps - d_eps)
    if d_eps == 0.0:
        p = max(p - modulus * geo[RETARDATION] * rate / hj, 0.0)
    return p, d_eps


@kernel(
    "Tuple((f8, i8, i8))"
    "(f8[:, ::1], i8, f8, f8, i8, i8, f8[::1], f8[::1], f8[::1], f8, b1, i8, f8[::1])"
)
def _slice(h, i, xa, xb, j_lo, j_hi, geo, pos, vel, dt, commit, direction, out):
    """Slice ``i``'s columns under the pin (its part [xa, xb] across the axis, cells j_lo to
    j_hi): their pressure summed into ``out`` (FZ, FY, the moment about x in X_COP, the top
    height in SINKAGE, the front contact in CONTACT, YIELDED); with ``commit`` their plastic
    flow applied. Returns the height-volume lost (m) and the first and last cell touched."""
    y0, dy, zt, radius, h_min = geo[Y0], geo[DY], geo[Z_TABLE], geo[RADIUS], geo[H_MIN]
    yc, zc = pos[1], pos[2]
    cover, area, xm = (xb - xa) / geo[DX], (xb - xa) * dy, 0.5 * (xa + xb)
    lost = 0.0
    j_back, j_front = -1, -1
    for j in range(j_lo, j_hi + 1):
        hj = h[i, j]
        if hj <= h_min:
            continue
        yj = y0 + (j + 0.5) * dy
        z_a = _surface(yj - 0.5 * dy - yc, radius, zc)
        z_b = _surface(yj + 0.5 * dy - yc, radius, zc)
        c = 0.5 * (z_a + z_b) - zt  # the column's height under the pin
        if c >= hj:
            continue
        if zt + hj > out[SINKAGE]:
            out[SINKAGE] = zt + hj
        rate = vel[2] - vel[1] * (z_b - z_a) / dy  # ċ: the pin's surface over the column
        p, d_eps = _column(hj, c, rate, geo, dt)
        out[FZ] += p * area
        out[FY] -= p * (xb - xa) * (z_b - z_a)  # normal to the surface: against the front arc
        out[X_COP] += p * area * xm
        if d_eps > 0.0:
            out[YIELDED] += cover
            if commit:
                dh = cover * hj * d_eps
                h[i, j] = hj - dh
                lost += dh
        if j_back < 0:
            j_back = j
        j_front = j
        if direction != 0:
            out[CONTACT] = max(out[CONTACT], (yj - yc) * direction + 0.5 * dy)
    return lost, j_back, j_front


@kernel("void(f8[:, ::1], f8[::1], f8[::1], f8[::1], f8, b1, f8[::1])")
def dough_step(h, geo, pos, vel, dt, commit, out):
    """The pin at ``pos`` moving at ``vel`` (its axis centre, m and m/s) on dough ``h``.

    Writes the force on the pin (``out[FX:FZ+1]``, N, through its axis at x = ``out[X_COP]``)
    and the contact's figures into ``out``; with ``commit`` the plastic flow of this ``dt``
    is applied to ``h``. Each column's pressure is :func:`_column`'s.
    """
    nx, ny = h.shape
    x0, y0, dx, dy, zt = geo[X0], geo[Y0], geo[DX], geo[DY], geo[Z_TABLE]
    radius, half_len, h_min = geo[RADIUS], 0.5 * geo[LENGTH], geo[H_MIN]
    xc, yc, zc = pos[0], pos[1], pos[2]
    for k in range(OUT_SIZE):
        out[k] = 0.0
    gap = max(zc - radius - zt, 0.0)
    direction = 1 if vel[1] > 1e-3 else (-1 if vel[1] < -1e-3 else 0)  # along the stroke
    i_lo, i_hi = _cells(xc - half_len, xc + half_len, x0, dx, nx)  # slices under the pin
    j_lo, j_hi = _cells(yc - radius, yc + radius, y0, dy, ny)  # its footprint along y
    for i in range(i_lo, i_hi + 1):
        xa = max(x0 + i * dx, xc - half_len)  # the part of slice i under the pin
        xb = min(x0 + (i + 1) * dx, xc + half_len)
        if xb <= xa:
            continue
        lost, j_back, j_front = _slice(
            h, i, xa, xb, j_lo, j_hi, geo, pos, vel, dt, commit, direction, out
        )
        if commit and lost > 0.0:
            out[FLOWED] += lost * dx * dy
            _transport(h, i, lost, j_back, j_front, direction, gap, dy, h_min)
    fz, h_top, front = out[FZ], out[SINKAGE], out[CONTACT]
    out[GAP] = gap
    out[X_COP] = out[X_COP] / fz if fz > 0.0 else xc
    v = vel[0]  # sliding along the axis: friction, regularised below v_eps
    out[FX] = -geo[FRICTION] * fz * v / math.sqrt(v * v + geo[V_EPS] * geo[V_EPS])
    out[SINKAGE] = max(h_top - (zc - radius), 0.0)
    out[CONTACT] = front
    out[PHI] = max(front, dy) / (max(front, dy) + gap)
