"""Simulated annealing with GraspIt!'s schedule and neighbour rule, vectorised over many chains.

GraspIt! (``SimAnn``) anneals one state at a time; here B chains advance together and every
step is a handful of array operations over all of them:

* schedule (Ingber): ``T(k) = T0 * exp(-c * k**(1/d))``, one temperature for neighbour
  generation (constant ``c_neighbor``) and one for acceptance (``c_accept``), starting at step
  ``k0``. GraspIt! runs its 40,000 steps from k0 = 30,000; a chain here runs ``steps`` steps that
  cover the same stretch of the schedule (``span`` GraspIt! steps), so it cools the same way in
  fewer, larger-temperature-drop steps. ``span = steps`` gives GraspIt!'s step-by-step schedule.
* neighbour: every variable moves by ``y * max_jump`` with Ingber's
  ``y = sign(u - 1/2) * T * ((1 + 1/T)**|2u - 1| - 1)``, u uniform; a draw that leaves the
  variable's range is drawn again (circular variables wrap).
* up to ``tries`` neighbours per step until one is legal (collision-free); a chain that finds
  none keeps its state for that step.
* acceptance: always if the energy is lower, otherwise with probability
  ``exp((E_old - E_new) * energy_scale / T)``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mgg.config import PlannerConfig

log = logging.getLogger(__name__)

#: evaluate(x (B, V)) -> (energy (B,), legal (B,) bool)
Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True, kw_only=True)
class Schedule:
    """GraspIt!'s annealing schedule (defaults: T0 = 1e6, k0 = 30000, c = 7, d = 8, scale 1e-6).

    ``t0_accept = 0`` anneals at zero temperature: only moves that lower the energy are taken.
    """

    t0_neighbor: float = 1e6
    t0_accept: float = 1e6
    c_neighbor: float = 7.0
    c_accept: float = 7.0
    d: float = 8.0
    k0: float = 30000.0
    span: float = 40000.0  # GraspIt! steps covered by the chain's ``steps`` steps
    steps: int = 400
    energy_scale: float = 1e-6

    @classmethod
    def from_config(cls, cfg: PlannerConfig, **changes) -> Schedule:
        kw = dict(t0_neighbor=cfg.t0, t0_accept=cfg.t0, c_neighbor=cfg.c_neighbor,
                  c_accept=cfg.c_accept, d=cfg.d, k0=float(cfg.k0),
                  span=float(cfg.schedule_span or cfg.steps), steps=cfg.steps,
                  energy_scale=cfg.energy_scale)
        kw.update(changes)
        return cls(**kw)

    def k(self, i: int | np.ndarray) -> np.ndarray:
        """GraspIt! step number of this chain's step i (0-based)."""
        return self.k0 + np.asarray(i, dtype=float) * (self.span / max(self.steps, 1))

    def neighbor_temperature(self, i: int | np.ndarray) -> np.ndarray:
        return cooling(self.t0_neighbor, self.c_neighbor, self.k(i), self.d)

    def accept_temperature(self, i: int | np.ndarray) -> np.ndarray:
        return cooling(self.t0_accept, self.c_accept, self.k(i), self.d)


def cooling(t0: float, c: float, k: np.ndarray | float, d: float) -> np.ndarray:
    """Ingber's schedule T0 * exp(-c * k^(1/d))."""
    return t0 * np.exp(-c * np.power(np.asarray(k, dtype=float), 1.0 / d))


def ingber_draw(u: np.ndarray, t: float | np.ndarray) -> np.ndarray:
    """Ingber's neighbour distribution on [-1, 1] from uniforms u in [0, 1] at temperature t."""
    u = np.asarray(u, dtype=float)
    t = np.asarray(t, dtype=float)
    v = np.abs(2.0 * u - 1.0)
    # T * ((1 + 1/T)^v - 1), evaluated in logs so tiny temperatures do not overflow
    y = t * np.expm1(v * np.log1p(1.0 / t))
    return np.where(u < 0.5, -y, y)


@dataclass(frozen=True)
class Bounds:
    """Ranges and maximum jumps of the search variables, (V,) each."""

    lower: np.ndarray
    upper: np.ndarray
    jump: np.ndarray
    circular: np.ndarray  # bool


def neighbors(x: np.ndarray, bounds: Bounds, t: float, rng: np.random.Generator,
              max_redraws: int = 100) -> np.ndarray:
    """GraspIt!'s neighbour of every state x (B, V) at neighbour temperature t.

    Each variable moves by ``ingber_draw(u, t) * jump``; circular variables wrap by one range;
    draws outside the range are drawn again (after ``max_redraws`` rounds the rest are clipped).
    """
    lo, hi, jump, circ = bounds.lower, bounds.upper, bounds.jump, bounds.circular
    width = hi - lo
    out = x + ingber_draw(rng.random(x.shape), t) * jump

    def wrap(v: np.ndarray, cols) -> np.ndarray:
        c, lo_c, hi_c, w_c = circ[cols], lo[cols], hi[cols], width[cols]
        v = np.where(c & (v > hi_c), v - w_c, v)
        return np.where(c & (v < lo_c), v + w_c, v)

    out = wrap(out, slice(None))
    bad = (out < lo) | (out > hi)
    rounds = 0
    while bad.any() and rounds < max_redraws:
        rows, cols = np.nonzero(bad)
        draw = x[rows, cols] + ingber_draw(rng.random(len(rows)), t) * jump[cols]
        out[rows, cols] = wrap(draw, cols)
        bad = (out < lo) | (out > hi)
        rounds += 1
    return np.clip(out, lo, hi)


def _try_batches(tries: int) -> list[int]:
    """Sizes of the successive batches of neighbour tries: 1, 2, 3, then the rest."""
    out, left = [], tries
    for n in (1, 2, 3):
        if left <= 0:
            break
        out.append(min(n, left))
        left -= out[-1]
    if left > 0:
        out.append(left)
    return out


@dataclass
class AnnealResult:
    """The chains after annealing: final and best (lowest energy, legal) states."""

    x: np.ndarray  # (B, V) final states
    energy: np.ndarray  # (B,) final energies (inf where a chain never became legal)
    best_x: np.ndarray  # (B, V)
    best_energy: np.ndarray  # (B,)
    window_x: np.ndarray  # (W, B, V) lowest-energy state of each window of the last steps
    window_energy: np.ndarray  # (W, B)
    accepted: np.ndarray  # (B,) number of accepted moves
    evaluations: int  # states evaluated in all (every chain, every try)


def anneal(x0: np.ndarray, evaluate: Evaluate, bounds: Bounds, schedule: Schedule,
           rng: np.random.Generator, tries: int = 10, windows: int = 1,
           callback: Callable[[int, np.ndarray, np.ndarray], None] | None = None) -> AnnealResult:
    """Anneal B chains from x0 (B, V) for ``schedule.steps`` steps.

    ``evaluate`` returns the energy and legality of a batch of states. Illegal starting states
    get infinite energy, so their first legal neighbour is always taken. ``callback(i, x, energy)``
    is called after every step with the chains' current states and energies.
    """
    x = np.array(x0, dtype=float, copy=True)
    b = x.shape[0]
    energy, legal = evaluate(x)
    energy = np.where(legal, energy, np.inf).astype(float)
    n_eval = b
    best_x, best_e = x.copy(), energy.copy()
    # the chain's last ``windows`` equal stretches (of its second half) each keep their best
    # state, like GraspIt!'s list of best states per plan
    w_n = max(int(windows), 1)
    half = schedule.steps // 2
    edges = half + np.linspace(0, schedule.steps - half, w_n + 1).astype(int)
    win_x = np.repeat(x[None], w_n, axis=0)
    win_e = np.full((w_n, b), np.inf)
    accepted = np.zeros(b, dtype=np.int64)
    for i in range(schedule.steps):
        t_n = float(schedule.neighbor_temperature(i))
        t_a = float(schedule.accept_temperature(i))
        cand = np.empty_like(x)
        cand_e = np.full(b, np.inf)
        found = np.zeros(b, dtype=bool)
        todo = np.arange(b)
        for n_try in _try_batches(max(tries, 1)):
            # n_try of a chain's remaining tries at once: the first legal one in draw order is
            # the one GraspIt!'s sequential loop would have taken
            src = np.repeat(todo, n_try)
            nb = neighbors(x[src], bounds, t_n, rng)
            e, ok = evaluate(nb)
            n_eval += len(src)
            ok2 = ok.reshape(len(todo), n_try)
            e2 = e.reshape(len(todo), n_try)
            anyok = ok2.any(axis=1)
            first = np.argmax(ok2, axis=1)
            sel = np.flatnonzero(anyok)
            ok_idx = todo[sel]
            cand[ok_idx] = nb.reshape(len(todo), n_try, -1)[sel, first[sel]]
            cand_e[ok_idx] = e2[sel, first[sel]]
            found[ok_idx] = True
            todo = todo[~anyok]
            if len(todo) == 0:
                break
        u = rng.random(b)
        lower = cand_e < energy
        if t_a > 0:
            with np.errstate(over="ignore", invalid="ignore"):
                p = np.exp((energy - cand_e) * schedule.energy_scale / t_a)
            take = found & (lower | (u < np.nan_to_num(p, nan=0.0)))
        else:
            take = found & lower
        x[take] = cand[take]
        energy[take] = cand_e[take]
        accepted += take
        better = energy < best_e
        best_x[better] = x[better]
        best_e[better] = energy[better]
        w = int(np.searchsorted(edges, i, side="right")) - 1
        if 0 <= w < w_n:
            wb = energy < win_e[w]
            win_x[w][wb] = x[wb]
            win_e[w][wb] = energy[wb]
        if callback is not None:
            callback(i, x, energy)
    return AnnealResult(x=x, energy=energy, best_x=best_x, best_energy=best_e, window_x=win_x,
                        window_energy=win_e, accepted=accepted,
                        evaluations=n_eval)


#: step of the finite differences of :func:`descend`, in units of each variable's max jump
FD_STEP = 1e-3
#: trial steps of :func:`descend` along the descent direction, as multiples of its step length
_TRIALS = (2.0, 1.0, 0.25)


@dataclass
class DescentResult:
    """States after :func:`descend`: (B, V) states, (B,) energies, evaluations made."""

    x: np.ndarray
    energy: np.ndarray
    evaluations: int


def descend(x0: np.ndarray, e0: np.ndarray, evaluate: Evaluate,
            energy: Callable[[np.ndarray], np.ndarray], bounds: Bounds, iterations: int,
            step: float = 0.02, tol: float = 0.0) -> DescentResult:
    """A local descent of legal states x0 (B, V) with energies e0 (B,): steepest descent on
    forward differences of the energy (``energy(x)`` -> (B,), no legality), each variable
    scaled by its max jump; per iteration three steps along the direction (2, 1 and 1/4 times
    the state's step length, in jump units) are evaluated with their legality and the lowest
    legal one below the current energy is taken (the step length becomes the one taken),
    otherwise the step length is quartered. A state stops early where a step gains ``tol`` or
less. Deterministic; costs V energies and three
    evaluations per state and iteration."""
    x = np.array(x0, dtype=float, copy=True)
    e = np.array(e0, dtype=float, copy=True)
    b, v = x.shape
    lo, hi, jump, circ = bounds.lower, bounds.upper, bounds.jump, bounds.circular
    width = hi - lo
    alpha = np.full(b, float(step))
    n_eval = 0
    rows = np.flatnonzero(np.isfinite(e))
    for _ in range(iterations):
        if len(rows) == 0:
            break
        xr = x[rows]
        # forward differences (backward where the variable is at its upper bound)
        h = FD_STEP * jump
        sgn = np.where(xr + h > hi, -1.0, 1.0)  # (R, V)
        probe = np.repeat(xr[:, None, :], v, axis=1)
        idx = np.arange(v)
        probe[:, idx, idx] += sgn * h
        ep = energy(probe.reshape(-1, v)).reshape(len(rows), v)
        n_eval += len(rows) * v
        g = (ep - e[rows, None]) / (sgn * FD_STEP)  # d E / d (x / jump)
        g = np.where(np.isfinite(g), g, 0.0)
        gn = np.sqrt(np.einsum("rv,rv->r", g, g))
        live = gn > 0
        rows, g, gn, xr = rows[live], g[live], gn[live], xr[live]
        if len(rows) == 0:
            break
        d = -(g / gn[:, None]) * jump  # (R, V), unit length in jump units
        t = np.asarray(_TRIALS)
        cand = xr[:, None, :] + (alpha[rows, None] * t[None, :])[..., None] * d[:, None, :]
        cand = np.where(circ & (cand > hi), cand - width, cand)
        cand = np.where(circ & (cand < lo), cand + width, cand)
        cand = np.clip(cand, lo, hi)
        ec, ok = evaluate(cand.reshape(-1, v))
        n_eval += cand.shape[0] * cand.shape[1]
        ec = np.where(ok, ec, np.inf).reshape(len(rows), len(t))
        k = np.argmin(ec, axis=1)
        best = ec[np.arange(len(rows)), k]
        e_old = e[rows]
        better = best < e_old
        acc = rows[better]
        x[acc] = cand[better, k[better]]
        e[acc] = best[better]
        gain = np.zeros(len(rows))
        gain[better] = e_old[better] - best[better]
        alpha[acc] = alpha[acc] * t[k[better]]
        alpha[rows[~better]] *= 0.25
        # a state stops where its step length has shrunk away or its last step gained little
        go = (alpha[rows] > 1e-4) & (~better | (gain > tol))
        rows = rows[go]
    return DescentResult(x=x, energy=e, evaluations=n_eval)
