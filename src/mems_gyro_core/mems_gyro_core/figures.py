"""Figures of the paper's results (Figs. 5-7 and the mismatch comparison).

Each figure draws the analytic prediction beside the simulation, with units
on every axis, so it can be read without the JSON.
"""

from __future__ import annotations

import math
import os
from typing import Dict, List

import numpy as np

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def fig_step(result: Dict, traces: Dict, out_dir: str) -> str:
    noisy = traces.get('noisy')
    fig, axes = plt.subplots(1, 2 if noisy else 1, figsize=(12 if noisy else 7, 4.5), squeeze=False)
    ax = axes[0][0]
    tw, vw = traces['step_warm']
    tc, vc, _, _ = traces['step_cold']
    rin = result['step']['input_dps']
    ax.plot(tc * 1e3, vc, color='tab:orange', lw=1.2, label='adaptive, both estimates from zero')
    ax.plot(tw * 1e3, vw, color='tab:blue', lw=1.4, label='adaptive, quadrature pre-converged')
    tau = result['step']['predicted_tau_ms'] * 1e-3
    tt = np.linspace(0, tw[-1], 400)
    ax.plot(tt * 1e3, rin * (1 - np.exp(-tt / tau)), 'k--', lw=1, label=f'1 - exp(-t a), 1/a = {tau * 1e3:.2f} ms')
    ax.axhline(rin, color='gray', lw=0.8)
    ax.set_xlabel('time [ms]')
    ax.set_ylabel('rate estimate [deg/s]')
    ax.set_title(f'{rin:g} deg/s step (noise-free)')
    ax.legend(loc='lower right', fontsize=8)
    ax.grid(alpha=0.3)
    if noisy:
        ax = axes[0][1]
        t, v, sigma = noisy
        sel = t <= min(t[-1], 0.1)
        ax.plot(t[sel] * 1e3, v[sel], lw=0.6, color='tab:blue', label='adaptive estimate (noise on)')
        ax.axhline(rin, color='k', lw=1, label='true rate')
        ax.axhline(rin + sigma, color='tab:red', ls='--', lw=1, label=f'+/- sigma (eq. 20) = {sigma:.3f} deg/s')
        ax.axhline(rin - sigma, color='tab:red', ls='--', lw=1)
        res = result['resolution']
        if res.get('simulated_dps') is not None:
            ax.set_title(f"Fig. 5: sigma simulated {res['simulated_dps']:.3f} over {res['run_s']:.1f} s, "
                         f"analytic {sigma:.3f} deg/s", fontsize=10)
        ax.set_xlabel('time [ms]')
        ax.set_ylabel('rate estimate [deg/s]')
        ax.legend(loc='lower right', fontsize=8)
        ax.grid(alpha=0.3)
    return _save(fig, out_dir, 'fig5_step.png')


def fig_sine(result: Dict, traces: Dict, out_dir: str) -> str:
    t, v, vin = traces['sine']
    si = result['sine']
    f = si['frequency_hz']
    fig, ax = plt.subplots(figsize=(8, 4.5))
    sel = t >= t[-1] - 4.0 / f
    ax.plot(t[sel] * 1e3, vin[sel], 'k', lw=1, label='true rate')
    ax.plot(t[sel] * 1e3, v[sel], color='tab:blue', lw=1.4,
            label=f"adaptive estimate: {si['amplitude_ratio']:.3f}, {si['phase_deg']:.1f} deg")
    from .metrics import fit_sine
    fi = fit_sine(t[sel], vin[sel], f)
    pred = fi.amplitude * si['predicted_amplitude_ratio'] * np.sin(
        2 * np.pi * f * t[sel] + fi.phase_rad + math.radians(si['predicted_phase_deg'])) + fi.offset
    ax.plot(t[sel] * 1e3, pred, 'r--', lw=1,
            label=f"two-pole prediction: {si['predicted_amplitude_ratio']:.3f}, {si['predicted_phase_deg']:.1f} deg")
    ax.set_xlabel('time [ms]')
    ax.set_ylabel('rate [deg/s]')
    ax.set_title(f"Fig. 6: {si['amplitude_dps']:g} deg/s sine at {f:g} Hz")
    ax.legend(loc='upper right', fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out_dir, 'fig6_sine.png')


def fig_quadrature(result: Dict, traces: Dict, out_dir: str) -> str:
    _, _, tq, q = traces['step_cold']
    qr = result['quadrature']
    fig, ax = plt.subplots(figsize=(8, 4.5))
    true_nd = qr['true_nd']
    scale = true_nd / qr['true'] if qr['true'] else 1.0
    ax.plot(tq * 1e3, q * scale, color='tab:green', lw=1.4, label='quadrature estimate')
    ax.axhline(true_nd, color='k', lw=1, label=f'true w_xy = {true_nd:.4g}')
    tau = qr['predicted_tau_ms'] * 1e-3
    tt = np.linspace(0, tq[-1], 400)
    ax.plot(tt * 1e3, true_nd * (1 - np.exp(-tt / tau)), 'k--', lw=0.8, label=f'1 - exp(-t a_q), 1/a_q = {tau * 1e3:.2f} ms')
    if not math.isnan(qr['t98_ms']):
        ax.axvline(qr['t98_ms'], color='gray', ls=':', label=f"within 2 % after {qr['t98_ms']:.1f} ms")
    ax.set_xlabel('time [ms]')
    ax.set_ylabel('quadrature w_xy [nondimensional]')
    ax.set_title('Fig. 7: quadrature estimate from zero')
    ax.legend(loc='lower right', fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out_dir, 'fig7_quadrature.png')


def fig_mismatch(result: Dict, out_dir: str) -> str:
    c, a = result['conventional'], result['adaptive']
    x = np.arange(len(c['mismatch_pct']))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    w = 0.27
    ax.bar(x - w, np.abs(c['rate_bias_dps']), w, label='conventional FB, simulated', color='tab:orange')
    ax.bar(x, np.abs(c['predicted_bias_dps']), w, label='conventional FB, predicted (eq. 7)', color='none',
           edgecolor='tab:orange', hatch='//')
    ax.bar(x + w, np.abs(a['rate_bias_dps']), w, label='adaptive add-on, simulated', color='tab:blue')
    ax.set_yscale('log')
    ax.set_xticks(x, [f'{m:g} %' for m in c['mismatch_pct']])
    ax.set_xlabel('sense/drive mode mismatch')
    ax.set_ylabel('|rate bias| [deg/s] (5 deg/s input)')
    ax.set_title('Quadrature leaks into the conventional readout, not the adaptive one')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis='y')
    return _save(fig, out_dir, 'fig_mismatch_bias.png')


def reproduce_figures(result: Dict, traces: Dict, out_dir: str) -> List[str]:
    return [fig_step(result, traces, out_dir), fig_sine(result, traces, out_dir),
            fig_quadrature(result, traces, out_dir), fig_mismatch(result, out_dir)]
