"""PNG figures of a closed-loop trace, in the spirit of the paper's figures 1 to 3.

* ``trajectories.png``: every planar agent's path, with triangles showing its heading;
* ``funnels.png``: ``rho^psi_k`` of each phase inside its funnel, with the triggers marked;
* ``inputs.png``: the held inputs ``u_hat`` (steps) and the continuous law ``u`` (thin);
* ``inter_event.png``: the time between triggers against the certified Zeno bound ``tau_i``.

matplotlib is an optional dependency (``pip install "stlverify[plot]"``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from .errors import StlVerifyError
from .trace import Trace

__all__ = ["plot_trace", "plot_case"]


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise StlVerifyError('plotting needs matplotlib: pip install "stlverify[plot]" (or pip install matplotlib)') from None
    return plt


def _agents(plant: Any) -> list[tuple[int, Any]]:
    agents = getattr(plant, "agents", None) or (plant,)
    out, off = [], 0
    for a in agents:
        out.append((off, a))
        off += a.n
    return out


def _trajectories(plt: Any, tr: Trace, spec: Any, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 5.5))
    sig = tr.signal()
    x = sig.states if sig is not None else np.zeros((0, spec.space.dim))
    for k, (off, agent) in enumerate(_agents(spec.plant), start=1):
        if agent.n < 2:
            continue
        line, = ax.plot(x[:, off], x[:, off + 1], lw=1.2, label=f"agent {k}")
        if agent.name in ("omnidirectional", "unicycle"):
            marks = np.minimum(np.searchsorted(sig.times, np.linspace(sig.times[0], sig.times[-1], 12)), x.shape[0] - 1)
            for i in marks:
                ax.plot(x[i, off], x[i, off + 1], marker=(3, 0, np.degrees(x[i, off + 2]) - 90.0),
                        ms=9, color=line.get_color(), ls="none")
        ax.plot(x[0, off], x[0, off + 1], "o", color=line.get_color(), ms=4)
    ax.set_xlabel("x1")
    ax.set_ylabel("x2")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"trajectories ({tr.controller}); triangles show the heading")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _funnels(plt: Any, tr: Trace, path: Path) -> None:
    fig, axes = plt.subplots(len(tr.phases), 1, figsize=(7, 2.6 * len(tr.phases)), squeeze=False)
    for ax, p in zip(axes[:, 0], tr.phases):
        ax.fill_between(p.t, p.funnel.rho_max - p.gamma, p.funnel.rho_max, color="tab:blue", alpha=0.15, label="funnel")
        ax.plot(p.t, p.rho, color="tab:blue", lw=1.2, label=rf"$\rho^{{\psi_{p.index}}}(x(t))$")
        ax.axhline(p.funnel.r, color="tab:green", ls="--", lw=0.8, label=f"r = {p.funnel.r:g}")
        if p.triggers.size:
            ax.plot(p.triggers, np.interp(p.triggers, p.t, p.rho), "|", color="k", ms=6, label="triggers")
        ax.set_xlabel("t (s)")
        ax.set_title(f"phase {p.index}: min margin {p.min_margin[0]:.3g}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _inputs(plt: Any, tr: Trace, spec: Any, path: Path) -> None:
    agents = _agents(spec.plant)
    fig, axes = plt.subplots(len(agents), 1, figsize=(7, 2.4 * len(agents)), squeeze=False, sharex=True)
    mo = 0
    for ax, (k, (_, agent)) in zip(axes[:, 0], enumerate(agents, start=1)):
        for j in range(agent.m):
            color = f"C{j}"
            for p in tr.phases:
                ax.plot(p.t, p.u_hat[:, mo + j], color=color, lw=1.0, drawstyle="steps-post",
                        label=f"u{j + 1}" if p is tr.phases[0] else None)
                ax.plot(p.t, p.u[:, mo + j], color=color, lw=0.5, alpha=0.5)
        for t in tr.triggers:
            ax.axvline(t, color="k", lw=0.2, alpha=0.3)
        mo += agent.m
        ax.set_ylabel(f"agent {k}")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=agent.m)
    axes[-1, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(f"held inputs u_hat (steps), law u (thin), {tr.triggers.size} triggers (grey)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _inter_event(plt: Any, tr: Trace, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for p in tr.phases:
        if p.triggers.size > 1:
            ax.semilogy(p.triggers[:-1], np.diff(p.triggers), ".", ms=3, label=f"phase {p.index}: t_(i+1) - t_i")
            if np.any(np.isfinite(p.tau)):
                ax.semilogy(p.triggers, p.tau, "-", lw=0.8, label=f"phase {p.index}: certified tau_i")
    ax.set_xlabel("t_i (s)")
    ax.set_ylabel("seconds")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=7)
    ax.set_title("inter-event times", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_trace(tr: Trace, spec: Any, directory: str | os.PathLike[str]) -> list[Path]:
    """Write the four figures into ``directory`` (created if needed); returns their paths."""
    plt = _pyplot()
    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise StlVerifyError(f"--plot {directory}: cannot create the directory ({e})") from None
    paths = [out / "trajectories.png", out / "funnels.png", out / "inputs.png", out / "inter_event.png"]
    _trajectories(plt, tr, spec, paths[0])
    _funnels(plt, tr, paths[1])
    _inputs(plt, tr, spec, paths[2])
    if tr.controller != "continuous":
        _inter_event(plt, tr, paths[3])
    else:
        paths.pop()
    return paths


def plot_case(tr: Trace, spec: Any, verdict: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """One figure of a counterexample: rho in its funnel per phase, the trajectory of the
    first two state coordinates, the triggers, and the failing check marked."""
    plt = _pyplot()
    out = Path(path)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ax = axes[0]
    for p in tr.phases:
        ax.fill_between(p.t, p.funnel.rho_max - p.gamma, p.funnel.rho_max, color="tab:blue", alpha=0.15)
        ax.plot(p.t, p.rho, color="tab:blue", lw=1.2)
        if p.triggers.size:
            ax.plot(p.triggers, np.interp(p.triggers, p.t, p.rho), "|", color="k", ms=6)
    t_bad = verdict.get("time")
    if t_bad is not None:
        ax.axvline(t_bad, color="tab:red", lw=1.0, label=f"{verdict['check']} fails")
        ax.legend(loc="lower right", fontsize=8)
    ax.set_xlabel("t (s)")
    ax.set_title(f"rho in its funnel; {verdict['check']}: margin {verdict.get('margin')}", fontsize=9)
    ax.grid(alpha=0.3)
    ax = axes[1]
    sig = tr.signal()
    x = sig.states if sig is not None else np.zeros((0, 1))
    if x.shape[1] >= 2:
        ax.plot(x[:, 0], x[:, 1], lw=1.2)
        ax.set_xlabel("x[0]")
        ax.set_ylabel("x[1]")
    else:
        ax.plot(sig.times, x[:, 0], lw=1.2)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("x")
    if tr.triggers.size:
        trig = np.array([sig.states[min(np.searchsorted(sig.times, t), len(sig) - 1)] for t in tr.triggers])
        if x.shape[1] >= 2:
            ax.plot(trig[:, 0], trig[:, 1], "k.", ms=3, label="triggers")
        else:
            ax.plot(tr.triggers, trig[:, 0], "k.", ms=3, label="triggers")
    if t_bad is not None:
        k = min(int(np.searchsorted(sig.times, t_bad)), len(sig) - 1)
        pt = (x[k, 0], x[k, 1]) if x.shape[1] >= 2 else (sig.times[k], x[k, 0])
        ax.plot(*pt, "x", color="tab:red", ms=10, mew=2, label="violation")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("trajectory", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
