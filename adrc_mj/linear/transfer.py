"""Transfer-function forms of linear ADRC (paper sect. 3.1 and 3.3), continuous and discrete.

One derivation covers the continuous ESO and both discrete observers. Substituting the control
law into the ESO (eqn:ADRC_CT_TF_Transfer_X) gives, in an operator ``p``,

    x = (p I - Psi)^-1 (b_w w + zeta L_p v),      u = (w - g^T x) / b0,

with ``w = k_1 r + k_r^T r_d`` the weighted reference, ``v = y`` and ``g = (k^T 1)``:

- continuous: ``p = s``, ``Psi = A_CL`` (eqn:ADRC_CT_TF_Transfer_ACL), ``b_w = b / b0``,
  ``L_p = l``, ``zeta = 1``;
- discrete: ``p = delta = (z - 1) / ts`` (the delta operator) and the discrete controller of
  :class:`adrc_mj.OutputADRC`. Predictive observer ``x[k+1] = Ad x + Bd u + L (y - c x)``:
  ``Psi_z = Ad - Bd g^T / b0 - L c``, ``b_w = Bd / b0``, ``zeta = 1``. Current observer
  ``x[k] = (I - L c) (Ad x[k-1] + Bd u[k-1]) + L y[k]``: ``Psi_z = (I - L c)(Ad - Bd g^T / b0)``,
  ``b_w = (I - L c) Bd / b0`` and ``zeta = z = 1 + ts delta`` (y[k] acts at once). Then
  ``z I - Psi_z = ts (delta I - Psi)`` with ``Psi = (Psi_z - I) / ts``, ``b_w -> b_w / ts``,
  ``L_p = L / ts``.

The delta operator keeps the discrete polynomials as well conditioned as the continuous ones
(their roots sit near the continuous ones instead of clustering at z = 1), and it makes the
discrete transfer functions the continuous formulas with s replaced by delta. The rightmost
column of Psi is zero (the disturbance estimate is cancelled by the control law), so
``det(p I - Psi) = p Delta(p)``: the integrator of G_FB. With

    N(p) = g^T adj(p I - Psi) L_p,        P(p) = det(p I - Psi - b_w g^T)

(matrix determinant lemma; P is monic of degree n+1 and its roots are the observer poles):

- ``G_FB = zeta N / (b0 p Delta)`` (eqn:Feedback_TF),
- ``G_BAR_PF = P / (zeta N)`` (eqn:PreFilter_TF_without_ref_derivatives),
- ``G_PF = G_R G_BAR_PF`` (eqn:PreFilter_TF_with_ref_derivatives_reformulation),
- ``G_FF = p^(n+1) / (b0 p Delta) = p^n / (b0 Delta)`` (eqn:ADRC_feedforward_TF),
- ``G~PF = (P - p^(n+1)) / N`` (eqn:PreFilter_TF_modified),

so that ``G_FB G_PF = G_R P / (b0 p Delta) = G_FB G_R G~PF + G_R G_FF``.

eADRC (eqn:eADRC_CT_SS_Observer, eqn:eADRC_CT_SS_Controller) has the input term ``-b u`` and the
law ``u = +g^T x_e / b0``: the two sign flips cancel in the ESO dynamics, so Psi, N and Delta
are those of oADRC and ``u = G_FB e`` (eqn:eADRC_CT_TF_Transfer_Umod), in continuous and in
discrete time alike (the paper's remark that the equivalence holds in discrete time):
eADRC is oADRC with ``G_PF = 1``. :func:`operator_form` derives each structure from its own
equations, with the sign of the input term as a parameter.
"""

from __future__ import annotations

from typing import NamedTuple, TypeAlias

import control
import numpy as np
import numpy.typing as npt
import scipy.linalg

from adrc_mj.kernel import tuning
from adrc_mj.kernel.design import STRUCTURES, ADRCDesign, PIDDesign
from adrc_mj.kernel.discretize import zoh
from adrc_mj.core.protocols import Controller, LinearPlant

__all__ = ["OperatorForm", "operator_form", "operator_form_of", "ADRCTransferFunctions",
           "transfer_functions", "transfer_functions_of", "delta_to_z", "pid_law",
           "feedback_law", "PlantModel", "LoopController"]


def _delta_model(order: int, ts: float | None) -> tuple[np.ndarray, np.ndarray]:
    """ESO model ``(A_p, b_p)`` in the operator: ``p x = A_p x + b_p b0 u``.

    Continuous (ts None): the integrator chain A and ``b / b0`` (eqn:ADRC_CT_SS_Observer).
    Discrete: the delta form ``A_p = (Ad - I) / ts`` of the exact ZOH model
    (:func:`adrc_mj.kernel.discretize.zoh`), free of the cancellation of ``Ad - I``. For the chain
    ``b_p = Bd / (b0 ts)`` equals ``A_p[:, n]`` (entries ``ts^(n-i-1) / (n-i)!``); taking it
    as that very column makes the rightmost column of Psi exactly zero.
    """
    A, _, _ = tuning.chain(order)
    A_p = A if ts is None else zoh(A, np.zeros(order + 1), ts, delta=True)[0]
    return A_p, A_p[:, order].copy()


class OperatorForm:
    """One ADRC as polynomials in the operator p: ``s`` (continuous) or ``delta = (z-1)/ts``.

    Built by :func:`operator_form`; see the module docstring for the derivation. All
    polynomials are numpy coefficient arrays, highest power first.

    Attributes
    ----------
    order, b0, omega_cl, k_eso : int, float, float, float
        The tuning.
    ts : float or None
        Sample time (s); None for the continuous ADRC.
    observer : {"current", "predictive"}
        Discrete observer form (ignored when ts is None).
    structure : {"output", "error"}
    ref_derivatives : int
        Reference derivatives used (m; 0 for eADRC).
    ref_gains : ndarray (m+1,)
        ``(k_1, k_2, ..., k_(m+1))`` with ``k_(n+1) = 1``: G_R's weights of ``r, r', ...,
        r^(m)`` (eqn:ADRC_CT_SS_Controller); ``(1.0,)`` for eADRC (``w = r``).
    zeta : ndarray
        ``(ts, 1)`` (``z = 1 + ts delta``) for the current observer, ``(1,)`` otherwise.
    delta_poly : ndarray (n+1,)
        ``Delta(p)``, monic: ``det(p I - Psi) = p Delta(p)``; its roots are the poles of G_FB
        besides the integrator.
    fb_num : ndarray (n+1,)
        ``N(p) = g^T adj(p I - Psi) L_p``.
    observer_poly : ndarray (n+2,)
        ``P(p) = det(p I - Psi - b_w g^T)``, monic, roots at the observer poles.
    psi, l_p, g : ndarray
        ``Psi`` (n+1, n+1), ``L_p`` (n+1,) and ``g = (k^T 1)`` (n+1,).
    """

    def __init__(self, order: int, b0: float, omega_cl: float, k_eso: float, ts: float | None,
                 observer: str, structure: str, ref_derivatives: int, psi: np.ndarray,
                 l_p: np.ndarray, b_w: np.ndarray, g: np.ndarray) -> None:
        self.order, self.b0, self.omega_cl, self.k_eso = order, b0, omega_cl, k_eso
        self.ts, self.observer, self.structure = ts, observer, structure
        self.ref_derivatives = ref_derivatives
        self.psi, self.l_p, self.g = psi, l_p, g
        n = order
        k_all = np.append(g[1:n], 1.0)  # (k_2 ... k_n 1), the gains of (r', ..., r^(n))
        self.kind = STRUCTURES[structure]
        self.ref_gains = (np.append(g[0], k_all[:ref_derivatives]) if self.kind.reference_channel
                          else np.array([1.0]))
        self.zeta = np.array([ts, 1.0]) if ts is not None and observer == "current" else np.ones(1)
        self.delta_poly = np.poly(psi[:n, :n])
        self.fb_num = _numerator(psi, l_p, g, k_eso * omega_cl)
        self.observer_poly = np.poly(psi + np.outer(b_w, g))  # Psi + b_w g^T: the observer

    def __repr__(self) -> str:
        return (f"OperatorForm(order={self.order}, b0={self.b0}, omega_cl={self.omega_cl}, "
                f"k_eso={self.k_eso}, ts={self.ts}, observer={self.observer!r}, "
                f"structure={self.structure!r}, ref_derivatives={self.ref_derivatives})")

    @property
    def continuous(self) -> bool:
        """True for the continuous ADRC (``ts is None``)."""
        return self.ts is None

    def operator(self, w: npt.ArrayLike) -> np.ndarray:
        """Operator value at the frequencies ``w`` (rad/s): ``j w``, or ``(e^(j w ts) - 1)/ts``.

        ``expm1`` keeps delta accurate at ``w ts << 1``.
        """
        w = np.asarray(w, dtype=float)
        ts = self.ts
        return 1j * w if ts is None else np.expm1(1j * w * ts) / ts

    def feedback_response(self, w: npt.ArrayLike) -> np.ndarray:
        """``G_FB`` at the frequencies ``w`` (rad/s), complex ndarray (eqn:Feedback_TF)."""
        p = self.operator(w)
        return (np.polyval(self.zeta, p) * np.polyval(self.fb_num, p)
                / (self.b0 * p * np.polyval(self.delta_poly, p)))

    def reference_response(self, w: npt.ArrayLike) -> np.ndarray:
        """Control signal per unit reference, ``G_FB G_PF``, at the frequencies ``w`` (rad/s).

        The reference derivatives are those of ``r = e^(j w t)``: ``r^(j) = (j w)^j r``, in
        discrete time too (there they are sampled, not differentiated by the controller).
        eADRC: ``G_FB`` (``G_PF = 1``).
        """
        if not self.kind.reference_channel:
            return self.feedback_response(w)
        p = self.operator(w)
        g_r = np.polyval(self.ref_gains[::-1], 1j * np.asarray(w, dtype=float))
        return g_r * np.polyval(self.observer_poly, p) / (self.b0 * p
                                                          * np.polyval(self.delta_poly, p))

    def feedback_state_space(self) -> control.StateSpace:
        """``G_FB`` as a python-control StateSpace (continuous, or discrete with dt = ts).

        From ``G_FB = zeta G'``, ``G' = (g^T / b0)(p I - Psi)^-1 L_p``; in z,
        ``G' = (g^T / b0)(z I - Psi_z)^-1 L`` and ``z G' = (g^T Psi_z / b0)(z I - Psi_z)^-1 L
        + g^T L / b0``.
        """
        c = self.g[None, :] / self.b0
        ts = self.ts
        if ts is None:
            return control.ss(self.psi, self.l_p[:, None], c, 0.0)
        psi_z = np.eye(self.order + 1) + ts * self.psi
        l_z = (ts * self.l_p)[:, None]
        if self.observer == "current":
            return control.ss(psi_z, l_z, c @ psi_z, c @ l_z, ts)
        return control.ss(psi_z, l_z, c, 0.0, ts)


def _numerator(psi: np.ndarray, l_p: np.ndarray, g: np.ndarray, scale: float) -> np.ndarray:
    """``N(p) = g^T adj(p I - Psi) L_p = (g^T L_p) prod(p - z_i)`` over the n zeros z_i of G'.

    The zeros are the finite QZ eigenvalues of the Rosenbrock pencil, computed in the scaled
    coordinates ``x_i / scale^i``, ``p / scale`` (``scale`` the observer bandwidth), where
    every entry is O(1). The determinant-lemma form ``det(p I - Psi + L_p g^T) -
    det(p I - Psi)`` is 10 to 100 times less accurate (a rank-one update of norm ``|L_p||g|``
    perturbs the moderate eigenvalues).
    """
    n1 = len(g)
    T = scale ** -np.arange(n1)
    pencil = np.block([[T[:, None] * psi / T[None, :] / scale, (T * l_p / scale)[:, None]],
                       [(g / T)[None, :], np.zeros((1, 1))]])
    singular = np.diag(np.append(np.ones(n1), 0.0))
    zeros = scipy.linalg.eigvals(pencil, singular)
    zeros = zeros[np.argsort(np.abs(zeros))[: n1 - 1]] * scale  # the rest are infinite
    return float(g @ l_p) * np.real(np.poly(zeros))


def operator_form(order: int, b0: float, omega_cl: float, k_eso: float, *,
                  ref_derivatives: int = 0, structure: str = "output", ts: float | None = None,
                  observer: str = "current") -> OperatorForm:
    """Derive the ADRC's transfer functions as polynomials in ``s`` or ``delta = (z-1)/ts``.

    Parameters
    ----------
    order : int
        Plant order n >= 1.
    b0 : float
        High-frequency gain estimate (nonzero).
    omega_cl, k_eso : float
        Bandwidth tuning (rad/s, ratio).
    ref_derivatives : int, 0..order
        Reference derivatives used by oADRC (0 = case A, order = case B); 0 for eADRC.
    structure : {"output", "error"}
    ts : float or None
        Sample time (s) of the discrete controller; None for the continuous one.
    observer : {"current", "predictive"}
        Discrete observer form (as in :class:`adrc_mj.OutputADRC`); ignored when ts is None.

    Returns
    -------
    OperatorForm
    """
    return operator_form_of(ADRCDesign(order, b0, omega_cl, k_eso, ts, observer, structure,
                                       ref_derivatives))


#: A plant as the linear analysis (:mod:`adrc_mj.linear.analysis`) takes it: a continuous SISO
#: python-control system without dead time, or a :class:`~adrc_mj.core.protocols.LinearPlant`
#: (its ``linear_model()`` and ``delay``).
PlantModel: TypeAlias = "LinearPlant | control.LTI"
#: A controller as the linear analysis takes it: its operator form, an ADRC design, or an
#: ADRC controller built from one (its ``design``).
LoopController: TypeAlias = "OperatorForm | ADRCDesign | Controller"


def operator_form_of(design: ADRCDesign) -> OperatorForm:
    """:func:`operator_form` of an :class:`adrc_mj.kernel.design.ADRCDesign` (its limits ignored)."""
    d, n, ts = design, design.order, design.ts
    A_p, b_p = _delta_model(n, ts)
    g = np.append(d.k, 1.0)
    L, l_p = (None, d.l) if ts is None else (d.l, d.l / ts)
    # ESO input term sign * b u: +1 for oADRC (eqn:ADRC_CT_SS_Observer), -1 for eADRC
    # (eqn:eADRC_CT_SS_Observer); the law b0 u = sign * (w - g^T x) feeds back -sign * g^T x.
    sign = d.kind.sign
    M = A_p + sign * np.outer(b_p, -sign * g)
    c = d.c
    I_Lc = (np.eye(n + 1) - np.outer(L, c) if L is not None and d.observer == "current"
            else np.eye(n + 1))
    psi = I_Lc @ M - np.outer(l_p, c)  # A_CL for ts None
    b_w = I_Lc @ b_p
    return OperatorForm(n, d.b0, d.omega_cl, d.k_eso, ts, d.observer, d.structure,
                        d.ref_derivatives, psi, l_p, b_w, g)


def pid_law(d: PIDDesign) -> control.TransferFunction:
    """The feedback law of the PID design as a z-transfer function (dt = ``d.ts``): the sum
    of its :meth:`~adrc_mj.kernel.design.PIDDesign.feedback_terms`, ``kp + ki ts / (z - 1) + kd /
    (tau + ts) (z - 1) / (z - a)``, ``a = tau / (tau + ts)``."""
    terms = [control.tf(list(num), list(den), d.ts) for num, den in d.feedback_terms()]
    return terms[0] + terms[1] + terms[2]


def feedback_law(design: ADRCDesign | PIDDesign) -> control.StateSpace:
    """The controller's C(z), ``y -> -u`` while unsaturated, as a discrete StateSpace
    (dt = ``design.ts``): an ADRC's ``G_FB`` (eqn:Feedback_TF,
    :meth:`OperatorForm.feedback_state_space`), a PID's :func:`pid_law`."""
    if isinstance(design, ADRCDesign):
        return operator_form_of(design).feedback_state_space()
    return control.ss(pid_law(design))


def delta_to_z(num: npt.ArrayLike, den: npt.ArrayLike,
               ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Turn a ratio of polynomials in ``delta = (z - 1)/ts`` into one in z (den monic).

    Parameters
    ----------
    num, den : array_like
        Coefficients in delta, highest power first.
    ts : float
        Sample time (s).

    Returns
    -------
    num_z, den_z : ndarray
        ``ts^D num((z-1)/ts)`` and ``ts^D den((z-1)/ts)``, ``D = max(deg num, deg den)``,
        both divided by the leading coefficient of ``den_z``.
    """
    num, den = np.atleast_1d(num).astype(float), np.atleast_1d(den).astype(float)
    degree = max(len(num), len(den)) - 1

    def convert(q: np.ndarray) -> np.ndarray:
        out = np.zeros(degree + 1)
        d = len(q) - 1
        for i, coef in enumerate(q):  # coef * delta^(d-i) = coef ts^-(d-i) (z-1)^(d-i)
            k = d - i
            out[degree - k:] += coef * ts ** (degree - k) * np.poly(np.ones(k))
        return out

    num_z, den_z = convert(num), np.trim_zeros(convert(den), "f")
    return num_z / den_z[0], den_z / den_z[0]


def _tf(num: npt.ArrayLike, den: npt.ArrayLike, ts: float | None, zeta_num: bool = False,
        zeta_den: bool = False) -> control.TransferFunction:
    """python-control TransferFunction of ``num/den`` in the operator (s, or delta in z).

    ``zeta_num`` / ``zeta_den`` multiply numerator / denominator by the current observer's
    ``zeta = z``, exactly (in z, not in delta).
    """
    num = np.trim_zeros(np.atleast_1d(num), "f")
    if ts is None:
        return control.tf(num, den)
    num_z, den_z = delta_to_z(num, den, ts)
    z = np.array([1.0, 0.0])
    return control.tf(np.polymul(num_z, z) if zeta_num else num_z,
                      np.polymul(den_z, z) if zeta_den else den_z, ts)


class ADRCTransferFunctions(NamedTuple):
    """Transfer functions of one ADRC (python-control ``TransferFunction``).

    ``u = G_FB (G_PF r - y)`` (eqn:ADRC_CT_TF_Representation), and where G_PF is improper
    ``u = G_FB (G_R G~PF r - y) + G_R G_FF r``
    (eqn:ADRC_CT_TF_Representation_feedforward_realizable).

    Attributes
    ----------
    fb : TransferFunction
        G_FB, from ``r - y`` to u (eqn:Feedback_TF, eqn:eADRC_CT_TF_Transfer_Umod).
    pf : TransferFunction
        G_PF (eqn:PreFilter_TF_with_ref_derivatives); 1 for eADRC. Continuous: SISO, the
        derivatives generated as ``s^j r``. Discrete: the derivatives are inputs of their own
        (sampled, not differentiated), so G_PF is the 1 x (m+1) row from
        ``(r, r', ..., r^(m))`` whose column j, ``k_(j+1) G_BAR_PF(z)``, is the channel of
        ``r^(j)`` (SISO when m = 0).
    pf_tilde : TransferFunction or None
        G~PF (eqn:PreFilter_TF_modified), acting on ``G_R r``. None where G_PF is proper and
        needs no split: eADRC, and the discrete current observer, whose G_FB has a direct
        feedthrough (y[k] acts on u[k]) so that ``G_BAR_PF(z) = P / (z N)`` is proper. With
        the predictive observer the split is the paper's with s replaced by delta:
        ``G~PF = (P - delta^(n+1)) / N``, ``G_FF = delta^n / (b0 Delta)``, i.e. the part
        ``(z - 1)^(n+1) / (b0 det(z I - Psi_z))``: proper, and like its continuous twin it
        cancels the integrator (``G_FF(z = 1) = 0``).
    ff : TransferFunction or None
        G_FF (eqn:ADRC_feedforward_TF) with the integrator cancelled; None as pf_tilde.
    r : TransferFunction or None
        G_R of eqn:PreFilter_TF_with_ref_derivatives_reformulation truncated to the m
        derivatives used: continuous ``k_1 + k_2 s + ... + k_(m+1) s^m`` (improper);
        discrete the static 1 x (m+1) gain row ``(k_1, ..., k_(m+1))``. None for eADRC.
    pf_bar : TransferFunction or None
        G_BAR_PF (eqn:PreFilter_TF_without_ref_derivatives), SISO; None for eADRC.
    """

    fb: control.TransferFunction
    pf: control.TransferFunction
    pf_tilde: control.TransferFunction | None
    ff: control.TransferFunction | None
    r: control.TransferFunction | None
    pf_bar: control.TransferFunction | None


def transfer_functions(order: int, b0: float, omega_cl: float, k_eso: float, *,
                       ref_derivatives: int = 0, structure: str = "output",
                       ts: float | None = None, observer: str = "current") -> ADRCTransferFunctions:
    """Transfer functions G_FB, G_PF, G~PF, G_FF, G_R of an ADRC (paper sect. 3.1, 3.3).

    Derived from the state-space form (see the module docstring); ``ts=None`` gives the
    continuous ADRC of the paper, a sample time the discrete controller of
    :class:`adrc_mj.OutputADRC` / :class:`adrc_mj.ErrorADRC` with that ``observer``.
    Parameters as :func:`operator_form`.

    Returns
    -------
    ADRCTransferFunctions
    """
    return transfer_functions_of(ADRCDesign(order, b0, omega_cl, k_eso, ts, observer,
                                            structure, ref_derivatives))


def transfer_functions_of(design: ADRCDesign) -> ADRCTransferFunctions:
    """:func:`transfer_functions` of an :class:`adrc_mj.kernel.design.ADRCDesign`."""
    f = operator_form_of(design)
    n, ts = f.order, f.ts
    p_delta = np.append(f.delta_poly, 0.0)  # p Delta(p) = det(pI - Psi)
    current = ts is not None and f.observer == "current"
    fb = _tf(f.fb_num, f.b0 * p_delta, ts, zeta_num=current)
    if not f.kind.reference_channel:
        return ADRCTransferFunctions(fb, control.tf(1, 1, 0 if ts is None else ts),
                                     None, None, None, None)
    pf_bar = _tf(f.observer_poly, f.fb_num, ts, zeta_den=current)
    gains = f.ref_gains
    if ts is None:
        g_r = control.tf(gains[::-1], [1.0])
        pf = g_r * pf_bar
    else:
        g_r = control.tf([[[k] for k in gains]], [[[1.0] for _ in gains]], ts)
        pf = control.tf([[np.asarray(k * pf_bar.num[0][0]) for k in gains]],
                        [[pf_bar.den[0][0] for _ in gains]], ts)
    if current:
        return ADRCTransferFunctions(fb, pf, None, None, g_r, pf_bar)
    pf_tilde = _tf(f.observer_poly[1:], f.fb_num, ts)  # P - p^(n+1): P is monic
    ff = _tf(np.eye(1, n + 1)[0], f.b0 * f.delta_poly, ts)  # p^n / (b0 Delta)
    return ADRCTransferFunctions(fb, pf, pf_tilde, ff, g_r, pf_bar)
