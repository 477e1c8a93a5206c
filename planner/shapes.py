"""Smooth convex object boundaries, parametrised by the outward normal angle.

A smooth, strictly convex planar boundary is fixed by its support function
h(psi): the boundary point whose outward normal (in the body frame) points at
angle psi is

    b(psi) = h(psi) e(psi) + h'(psi) e_perp(psi),    e = (cos psi, sin psi),

with db/dpsi = (h + h'') e_perp, so the radius of curvature is h + h'' and the
arc length s of Section 4 satisfies ds = (h + h'') dpsi. Using psi in place of
s makes the contact coordinate and the normal one variable. A new shape only
needs h and its first three derivatives.

The moment of a normal contact force about the centre follows at once:
rho x n_in = h'(psi) for the inward unit normal n_in = -R(phi_O) e(psi), so in
Eq. (32) each normal force F_i contributes F_i h'(psi_i).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.models import CircleShape, EllipseShape

#: Harmonics (in cos 2k psi) of an ellipse's support function in the rolling integral.
FOURIER_TERMS = 48


@dataclass(frozen=True)
class SupportShape:
    """Base class: subclasses give h(psi) and derivatives (orders 0-3) [m]."""

    def h(self, psi: np.ndarray, order: int = 0) -> np.ndarray:  # pragma: no cover - abstract
        """Evaluate the support function h(psi), or its derivative of order ``order``.

        Parameters
        ----------
        psi : numpy.ndarray
            Outward normal angle in the body frame [rad].
        order : int
            Which derivative d^order h / d psi^order to return, 0 to 3.

        Returns
        -------
        numpy.ndarray
            The derivative at each ``psi``, same shape [m] (the k-th in m/rad^k).
        """
        raise NotImplementedError

    @property
    def mean_radius(self) -> float:
        """Mean of h over psi [m]: the radius of the circle with the boundary's perimeter.

        By Cauchy's formula the perimeter is the integral of h over a turn (the h'' of
        ds = (h + h'') dpsi integrates to zero); 256 samples of the periodic h.
        """
        psi = np.linspace(0.0, 2 * np.pi, 256, endpoint=False)
        return float(np.mean(self.h(psi)))

    def h_orders(self, psi: np.ndarray, order: int) -> tuple[np.ndarray, ...]:
        """Return h and its derivatives of orders 1 to ``order`` at ``psi``, as :meth:`h` does.

        The same numbers as ``tuple(self.h(psi, k) for k in range(order + 1))``, which is
        what this base class returns; a shape whose derivatives share their work (the
        ellipse's chain from u = h^2) computes them in one pass. Raises ValueError for an
        order outside 0..3, as :meth:`h` does.
        """
        if not 0 <= order <= 3:
            raise ValueError(f"order must be 0..3, got {order}")
        return tuple(self.h(psi, k) for k in range(order + 1))

    def boundary(self, psi: np.ndarray) -> np.ndarray:
        """Body-frame point with outward normal angle psi, shape (..., 2) [m]."""
        psi = np.asarray(psi, dtype=float)
        h, dh = self.h_orders(psi, 1)
        c, s = np.cos(psi), np.sin(psi)
        return np.stack([h * c - dh * s, h * s + dh * c], axis=-1)

    def boundary_and_dpsi(self, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`boundary` and :meth:`boundary_dpsi` at ``psi`` from one :meth:`h_orders`."""
        psi = np.asarray(psi, dtype=float)
        h, dh, d2h = self.h_orders(psi, 2)
        c, s = np.cos(psi), np.sin(psi)
        rho = h + d2h
        return (np.stack([h * c - dh * s, h * s + dh * c], axis=-1),
                np.stack([-rho * s, rho * c], axis=-1))

    def rolling_terms(self, chi, xp=np):
        """Return h, h' at psi = pi + chi and the integral of h from pi to pi + chi, over ``xp``.

        ``chi = phi_i - phi_O`` [rad] is the palm angle relative to the body, so
        ``psi = chi + pi`` is the body-frame outward normal angle at palm i's contact
        (the planner's convention, :mod:`planner.reach`). The integral gives the
        rolling constraint of the controller (:mod:`controller.contact`): the arc
        length rolled is ``s = h' + int h dpsi``, ``ds = (h + h'') dpsi``. ``xp`` is any
        namespace with cos, sin, sqrt (numpy, or CasADi SX for the compiled models).
        Returns (h [m], h' [m], int_pi^psi h [m rad]).
        """
        raise NotImplementedError  # pragma: no cover - abstract

    def boundary_dpsi(self, psi: np.ndarray) -> np.ndarray:
        """Return the tangent d b / d psi = (h + h'') e_perp, shape (..., 2) [m/rad]."""
        psi = np.asarray(psi, dtype=float)
        h, _, d2h = self.h_orders(psi, 2)
        rho = h + d2h
        return np.stack([-rho * np.sin(psi), rho * np.cos(psi)], axis=-1)


@dataclass(frozen=True)
class Circle(SupportShape):
    """h(psi) = R. ``radius`` may be a symbolic (CasADi) scalar in :meth:`rolling_terms`."""

    radius: float

    def h(self, psi, order=0):
        """Evaluate h = R (``order`` 0) or its derivatives, all zero, at ``psi`` [rad] -> [m]."""
        psi = np.asarray(psi, dtype=float)
        return np.full_like(psi, self.radius) if order == 0 else np.zeros_like(psi)

    def rolling_terms(self, chi, xp=np):
        """(R, 0, R chi): the disc's rolled arc length R chi (Section 2.3)."""
        return self.radius, 0.0, self.radius * chi


@dataclass(frozen=True)
class Ellipse(SupportShape):
    """h(psi) = sqrt(a^2 cos^2 psi + b^2 sin^2 psi)."""

    a: float
    b: float

    def h(self, psi, order=0):
        """Evaluate h or its derivative of order 1-3 at ``psi`` [rad], in closed form [m].

        With u = h^2 = p + q cos 2 psi, p = (a^2 + b^2) / 2, q = (a^2 - b^2) / 2, the
        derivatives follow from u = h^2: 2 h h' = u', 2 h h'' = u'' - 2 h'^2 and
        2 h h^(3) = u^(3) - 6 h' h''. Raises ValueError for an order outside 0..3
        (:meth:`h_orders` checks it).
        """
        return self.h_orders(psi, order)[order]

    def h_orders(self, psi, order):
        """Return h and its derivatives up to ``order`` (0..3) from one pass of the chain."""
        if not 0 <= order <= 3:
            raise ValueError(f"order must be 0..3, got {order}")
        psi = np.asarray(psi, dtype=float)
        c2 = np.cos(2 * psi)
        s2 = np.sin(2 * psi)
        p = 0.5 * (self.a**2 + self.b**2)
        q = 0.5 * (self.a**2 - self.b**2)
        u = p + q * c2  # h^2
        h = np.sqrt(u)
        out = [h]
        if order >= 1:
            du = -2 * q * s2
            h1 = du / (2 * h)
            out.append(h1)
        if order >= 2:
            d2u = -4 * q * c2
            h2 = (d2u - 2 * h1**2) / (2 * h)
            out.append(h2)
        if order >= 3:
            d3u = 8 * q * s2
            out.append((d3u - 6 * h1 * h2) / (2 * h))
        return tuple(out)

    @property
    def fourier(self) -> np.ndarray:
        """Coefficients A_k of h(psi) = A_0 + sum_k A_k cos(2 k psi), k = 0..FOURIER_TERMS [m].

        h is even and pi-periodic; its coefficients fall as ((a - b) / (a + b))^k, so the
        series (from numpy's real FFT of h on a fine grid) is exact to round-off for
        moderate aspect ratios; a tail above 1e-14 a is refused, terms below 1e-16 a (FFT round-off) dropped.
        """
        n = 4 * FOURIER_TERMS
        psi = np.pi * np.arange(n) / n
        c = np.fft.rfft(self.h(psi)).real / n
        c[1:] *= 2
        tail = np.max(np.abs(c[FOURIER_TERMS:]))
        if tail > 1e-14 * max(self.a, self.b):
            raise ValueError(f"ellipse ({self.a}, {self.b}) is too elongated for the "
                             f"{FOURIER_TERMS}-term rolling series (tail {tail:.1e} m)")
        keep = np.nonzero(np.abs(c[:FOURIER_TERMS]) > 1e-16 * max(self.a, self.b))[0]
        return c[:keep[-1] + 1]  # the terms that matter (about 20 for a / b = 1.44)

    def rolling_terms(self, chi, xp=np):
        """h, h' at pi + chi (closed form) and int_pi^(pi+chi) h (its Fourier series).

        With h = A_0 + sum A_k cos 2k psi, int_pi^(pi+chi) h = A_0 chi + sum A_k sin(2k chi)/(2k).
        """
        p = 0.5 * (self.a**2 + self.b**2)
        q = 0.5 * (self.a**2 - self.b**2)
        c2, s2 = xp.cos(2 * chi), xp.sin(2 * chi)  # cos 2 psi = cos 2 chi (psi = chi + pi)
        h = xp.sqrt(p + q * c2)
        dh = -q * s2 / h
        A = self.fourier
        integral = A[0] * chi
        for k in range(1, len(A)):
            integral = integral + A[k] / (2 * k) * xp.sin(2 * k * chi)
        return h, dh, integral


def shape_from_model(model: CircleShape | EllipseShape) -> SupportShape:
    """Build the support-function shape of a request's object boundary.

    Parameters
    ----------
    model : CircleShape or EllipseShape
        The ``object.shape`` of a request (radius, or semi-axes along body x and y [m]).

    Returns
    -------
    SupportShape
        :class:`Circle` or :class:`Ellipse` with the same dimensions [m].
    """
    if isinstance(model, CircleShape):
        return Circle(model.radius)
    a, b = model.semi_axes
    return Ellipse(a, b)
