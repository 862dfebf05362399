"""The fused-kernel candidates of issue 13 side by side: numba (the one kept,
``physics.fused``) and ``torch.compile`` of the same rearranged period, one graph per period.

    python benchmarks/kernel_candidates.py [--seconds 2] [--batches 1 256]

Both compute what :func:`physics.fused.fused_period` computes (float64, φ = A p, I_0 as a
running sum, shape terms of all 2n + 1 stage times at once), under one thread; the torch
version is checked against the numba one before it is timed. Prints periods per second,
the compile time, and the ratio, alternating the two in rounds.
"""

from __future__ import annotations

import argparse
import functools
import math
import statistics
import time

import torch
from simulator_throughput import DEFAULT_DT, alternated

from ber_torchrl.envs.physics.fused import _constants, fused_period
from ber_torchrl.envs.physics.pneumatic import PneumaticParams, path_biases


def torch_period(b_a, b_a_pre, c, state, angle, params: PneumaticParams, dt: float):
    """One period in torch ops only, the RK4 loop unrolled into the compiled graph."""
    n_steps = round(params.period / dt)
    body, friction = params.body, params.friction
    h, omega = body.segment_length, 2 * math.pi / params.period
    bias, bias_pre = path_biases(b_a), path_biases(b_a_pre)
    t = (torch.arange(2 * n_steps + 1, dtype=state.dtype) * (0.5 * dt)).view(1, -1, 1)
    phase = c.view(-1, 1, 1) * omega * t + torch.arange(4, dtype=state.dtype) * (math.pi / 2)
    ramp = ((bias - bias_pre) / params.period).unsqueeze(1)
    p = params.p_m * torch.sin(phase) + bias_pre.unsqueeze(1) + ramp * t
    dp = params.p_m * c.view(-1, 1, 1) * omega * torch.cos(phase) + ramp
    ddp = -params.p_m * omega**2 * torch.sin(phase)
    phi, phi_t, phi_tt = (x @ angle.T for x in (p, dp, ddp))  # [B, T, N]
    cos, sin = torch.cos(phi), torch.sin(phi)
    f = torch.stack(
        [
            cos,
            sin,
            -phi_t * sin,
            phi_t * cos,
            -phi_tt * sin - phi_t**2 * cos,
            phi_tt * cos - phi_t**2 * sin,
        ]
    )
    running = h * (torch.cumsum(f, -1) - 0.5 * f)
    rx, ry, drx, dry, ddrx, ddry = running - running.mean(-1, keepdim=True)
    inertia = (rx * rx + ry * ry).sum(-1)
    spin = 2 * (rx * drx + ry * dry).sum(-1) / inertia
    deform = (rx * ddry - ry * ddrx).sum(-1) / inertia
    lever_f, shape_f = rx * sin - ry * cos, drx * cos + dry * sin
    lever_n, shape_n = rx * cos + ry * sin, dry * cos - drx * sin
    scale = body.gravity * h / body.length

    def deriv(x, k):
        ct, st = torch.cos(x[:, 2:3]), torch.sin(x[:, 2:3])
        vx, vy, w = ct * x[:, 3:4] + st * x[:, 4:5], ct * x[:, 4:5] - st * x[:, 3:4], x[:, 5:6]
        co, si = cos[:, k], sin[:, k]
        u_f = co * vx + si * vy + lever_f[:, k] * w + shape_f[:, k]
        u_n = co * vy - si * vx + lever_n[:, k] * w + shape_n[:, k]
        inv = torch.rsqrt(u_f * u_f + u_n * u_n + friction.v_reg**2)
        mu_l = friction.mu_b + (friction.mu_f - friction.mu_b) * 0.5 * (
            1 + u_f * torch.rsqrt(u_f * u_f + friction.v_reg**2)
        )
        g_f, g_n = -mu_l * u_f * inv, -friction.mu_t * u_n * inv
        lx = scale * (g_f * co - g_n * si).sum(-1, keepdim=True)
        ly = scale * (g_f * si + g_n * co).sum(-1, keepdim=True)
        torque = (g_f * lever_f[:, k] + g_n * lever_n[:, k]).sum(-1, keepdim=True)
        alpha = torque * body.gravity / inertia[:, k : k + 1] - spin[:, k : k + 1] * w
        alpha = alpha - deform[:, k : k + 1]
        return torch.cat([x[:, 3:6], ct * lx - st * ly, st * lx + ct * ly, alpha], -1)

    x = state
    for step in range(n_steps):
        k = 2 * step
        k1 = deriv(x, k)
        k2 = deriv(x + 0.5 * dt * k1, k + 1)
        k3 = deriv(x + 0.5 * dt * k2, k + 1)
        k4 = deriv(x + dt * k3, k + 2)
        x = x + (dt / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="timing budget per cell")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 256])
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    params = PneumaticParams()
    angle = torch.from_numpy(_constants(params)[0])
    compiled = torch.compile(torch_period, dynamic=False)
    print("| batch B | numba periods/s | torch.compile periods/s | compile (s) | numba / compile |")
    print("|---|---|---|---|---|")
    for batch in args.batches:
        g = torch.Generator().manual_seed(0)
        b_a = (torch.rand(batch, 2, generator=g, dtype=torch.float64) * 2 - 1) * params.b_m
        b_pre = (torch.rand(batch, 2, generator=g, dtype=torch.float64) * 2 - 1) * params.b_m
        c = torch.where(torch.rand(batch, generator=g) < 0.5, -1.0, 1.0).double()
        state = torch.zeros(batch, 6, dtype=torch.float64)
        start = time.perf_counter()
        got = compiled(b_a, b_pre, c, state, angle, params, DEFAULT_DT)
        compile_s = time.perf_counter() - start
        expected = fused_period(b_a, b_pre, c, state, DEFAULT_DT, params)
        torch.testing.assert_close(got, expected, rtol=1e-9, atol=1e-12)
        inputs = (b_a, b_pre, c, state)
        runs = {
            "numba": functools.partial(fused_period, *inputs, DEFAULT_DT, params),
            "compile": functools.partial(compiled, *inputs, angle, params, DEFAULT_DT),
        }
        rates = alternated(runs, batch, args.seconds, args.rounds)
        ratio = statistics.median(a / b for a, b in zip(*rates.values(), strict=True))
        numba_rate, compile_rate = (statistics.median(rates[k]) for k in runs)
        cells = f"{numba_rate:,.0f} | {compile_rate:,.0f} | {compile_s:.0f} | {ratio:.1f}x"
        print(f"| {batch} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
