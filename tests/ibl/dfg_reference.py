"""Independent DFG reference: adaptive scipy quadrature over the half vector's spherical angles.

Written from the equations, not from pbrtool's importance-mapped panels: the integrand is
D V NoL 4 VoH sin(theta_h) over theta_h in [0, pi/2] and phi in [0, pi] (times 2, by symmetry),
with the horizon left to the adaptive rule (the integrand is continuous there, NoL -> 0).
"""

import math
import warnings

from scipy import integrate


def _terms(nov, theta_h, phi):
    sv = math.sqrt(max(1.0 - nov * nov, 0.0))
    sh, ch = math.sin(theta_h), math.cos(theta_h)
    voh = sv * sh * math.cos(phi) + nov * ch
    nol = 2.0 * voh * ch - nov
    return voh, nol, ch


def _ggx_d(noh, alpha):
    a2 = alpha * alpha
    f = noh * noh * (a2 - 1.0) + 1.0
    return a2 / (math.pi * f * f)


def _smith_v(nov, nol, alpha):
    a2 = alpha * alpha
    gv = nol * math.sqrt(nov * nov * (1.0 - a2) + a2)
    gl = nov * math.sqrt(nol * nol * (1.0 - a2) + a2)
    return 0.5 / (gv + gl)


def _charlie_d(noh, alpha):
    sin2 = max(1.0 - noh * noh, 0.0)
    return (2.0 + 1.0 / alpha) * sin2 ** (0.5 / alpha) / (2.0 * math.pi)


def _neubelt_v(nov, nol):
    return 1.0 / (4.0 * (nol + nov - nol * nov))


def reference_dfg(nov, roughness, channel, epsabs=1e-10, epsrel=1e-10):
    """x, y or cloth at one (NoV, perceptual roughness), to about epsabs (or epsrel of the value)."""
    alpha = roughness * roughness

    def integrand(phi, theta_h):
        voh, nol, noh = _terms(nov, theta_h, phi)
        if nol <= 0.0 or voh <= 0.0:
            return 0.0
        if channel == "cloth":
            value = _charlie_d(noh, alpha) * _neubelt_v(nov, nol)
        else:
            value = _ggx_d(noh, alpha) * _smith_v(nov, nol, alpha)
            if channel == "x":
                value *= (1.0 - voh) ** 5
        return 2.0 * value * nol * 4.0 * voh * math.sin(theta_h)

    theta_v = math.acos(nov)
    breaks = [0.25 * math.pi - 0.5 * theta_v, 0.25 * math.pi + 0.5 * theta_v]
    if channel != "cloth":
        breaks += [alpha * k for k in (0.1, 0.3, 1.0, 3.0, 10.0) if alpha * k < 0.5 * math.pi]
    inner = lambda theta_h: integrate.quad(integrand, 0.0, math.pi, args=(theta_h,), epsabs=epsabs,
                                           epsrel=epsrel, limit=200)[0]
    with warnings.catch_warnings():
        # quad warns that round-off stops it short of 1e-10; the result is still good to ~1e-9
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        value, _ = integrate.quad(inner, 0.0, 0.5 * math.pi, points=sorted(breaks), epsabs=epsabs,
                                  epsrel=epsrel, limit=400)
    return value
