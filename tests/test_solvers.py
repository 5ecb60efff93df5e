"""Solvers against diffusers' schedulers: schedules, grids, and full chains with the same noise."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler
from tiny_policy import TinyPolicy

from wrappers import make_alphas_cumprod, make_solver, sample_chunk
from wrappers.sampling import denoise
from wrappers.schedule import ddpm_ddim_timesteps, dpm_timesteps

SCHEDULES = ["linear", "scaled_linear", "squaredcos_cap_v2"]


@pytest.mark.parametrize("schedule", SCHEDULES)
def test_alphas_cumprod_match_diffusers(schedule):
    ref = DDPMScheduler(num_train_timesteps=100, beta_schedule=schedule).alphas_cumprod
    assert torch.equal(make_alphas_cumprod(100, schedule), ref)


@pytest.mark.parametrize("spacing", ["leading", "trailing", "linspace"])
@pytest.mark.parametrize("steps", [1, 3, 10, 16, 33, 100])
def test_timestep_grids_match_diffusers(spacing, steps):
    for cls, ours in [
        (DDPMScheduler, ddpm_ddim_timesteps),
        (DDIMScheduler, ddpm_ddim_timesteps),
        (DPMSolverMultistepScheduler, dpm_timesteps),
    ]:
        s = cls(num_train_timesteps=100, timestep_spacing=spacing, steps_offset=1 if spacing == "leading" else 0)
        s.set_timesteps(steps)
        assert np.array_equal(ours(100, steps, spacing, s.config.steps_offset), s.timesteps.numpy()), cls.__name__


def _diffusers_chain(policy, scheduler, obs, x, generator=None):
    for t in scheduler.timesteps:
        eps = policy.predict_noise(obs, x, torch.full((x.shape[0],), int(t)))
        x = scheduler.step(eps, t, x, generator=generator).prev_sample
    return x


CASES = [
    ("ddpm", DDPMScheduler, {}, 100),
    ("ddpm", DDPMScheduler, {}, 10),
    ("ddpm", DDPMScheduler, {"timestep_spacing": "trailing"}, 16),
    ("ddpm", DDPMScheduler, {"clip_sample": False, "beta_schedule": "linear"}, 25),
    ("ddim", DDIMScheduler, {}, 16),
    ("ddim", DDIMScheduler, {"set_alpha_to_one": False, "steps_offset": 1}, 10),
    ("ddim", DDIMScheduler, {"timestep_spacing": "trailing", "eta": 0.7}, 16),
    ("ddim", DDIMScheduler, {"timestep_spacing": "linspace", "clip_sample": False}, 8),
    ("dpmsolver++", DPMSolverMultistepScheduler, {}, 16),
    ("dpmsolver++", DPMSolverMultistepScheduler, {}, 10),
    ("dpmsolver++", DPMSolverMultistepScheduler, {"timestep_spacing": "trailing"}, 16),
    ("dpmsolver++", DPMSolverMultistepScheduler, {"timestep_spacing": "leading", "final_sigmas_type": "sigma_min"}, 12),
]


@pytest.mark.parametrize("name,cls,options,steps", CASES)
def test_full_chain_matches_diffusers(name, cls, options, steps):
    options = dict(options)
    eta = options.pop("eta", 0.0)
    beta_schedule = options.pop("beta_schedule", "squaredcos_cap_v2")
    policy = TinyPolicy(beta_schedule=beta_schedule, clip_sample=options.get("clip_sample", True))
    obs = torch.randn(5, 2, 3)
    x = torch.randn(5, 16, 2)
    kwargs = {"num_train_timesteps": 100, "beta_schedule": beta_schedule, **options}
    if cls is DPMSolverMultistepScheduler:
        kwargs.update(algorithm_type="dpmsolver++", solver_order=2)
    scheduler = cls(**kwargs)
    scheduler.set_timesteps(steps)
    with torch.no_grad():
        if eta:
            step = scheduler.step
            scheduler.step = lambda *a, **k: step(*a, eta=eta, **k)
        ref = _diffusers_chain(policy, scheduler, obs, x, torch.Generator().manual_seed(7))
    solver = make_solver(name, policy.alphas_cumprod, steps, **({"eta": eta} if name == "ddim" else {}), **options)
    ours = sample_chunk(policy, obs, solver, init_latents=x, generator=torch.Generator().manual_seed(7))
    err = (ours - ref).abs().max().item()
    # float32 parity: 1e-5 absolute, or a few ulps of the chain's magnitude (unclipped chains reach |x| ~ 5e3,
    # where one ulp is 5e-4, and torch's float32 sqrt is not correctly rounded on every CPU, numpy's is)
    tol = max(1e-5, 1e-6 * ref.abs().max().item())
    print(f"\n[parity] {name} steps={steps} eta={eta} {options}: max abs error {err:.2e} (tolerance {tol:.1e})")
    assert err < tol, f"{name} {options} max abs error {err:.2e}"


@pytest.mark.parametrize("name", ["ddpm", "ddim", "dpmsolver++"])
def test_mixed_grid_indices_equal_separate_runs(name):
    """A batch whose members start at different grid indices equals running each member alone."""
    policy = TinyPolicy()
    solver = make_solver(name, policy.alphas_cumprod, 12, clip_sample=True)
    obs, x = torch.randn(4, 2, 3), torch.randn(4, 16, 2)
    start = torch.tensor([12, 5, 1, 8])
    noise_seq = {b: torch.Generator().manual_seed(b) for b in range(4)}

    def noise_fn(rows):
        return torch.stack([torch.randn(16, 2, generator=noise_seq[int(r)]) for r in rows])

    batched = denoise(policy, solver, obs, x, start, noise_fn)
    for b in range(4):
        g = torch.Generator().manual_seed(b)
        alone = denoise(
            policy,
            solver,
            obs[b : b + 1],
            x[b : b + 1],
            start[b : b + 1],
            lambda rows, g=g: torch.randn(len(rows), 16, 2, generator=g),
        )
        assert torch.allclose(batched[b], alone[0], atol=1e-6), b


def test_restart_continues_deterministic_chain():
    """For DDIM, restarting from the latent a full chain visited at grid index i reproduces its output."""
    policy = TinyPolicy()
    solver = make_solver("ddim", policy.alphas_cumprod, 16)
    obs, x = torch.randn(2, 2, 3), torch.randn(2, 16, 2)
    rec, tail = torch.empty(2, 16, 16, 2), torch.empty(2, 16, 2)
    full = denoise(policy, solver, obs, x, torch.tensor([16, 16]), None, rec, tail)
    for i in (1, 7, 16):
        again = denoise(policy, solver, obs, rec[:, i - 1], torch.tensor([i, i]))
        assert torch.allclose(again, full, atol=1e-6)
    assert torch.equal(rec[:, 15], x)


def test_solver_rejects_bad_arguments():
    ac = make_alphas_cumprod(100)
    with pytest.raises(ValueError, match="unknown solver"):
        make_solver("euler", ac)
    with pytest.raises(ValueError, match="DDPM takes no option 'eta'"):
        make_solver("ddpm", ac, eta=0.5)  # an option of another solver is refused, not dropped
    with pytest.raises(ValueError, match="num_inference_steps"):
        make_solver("ddim", ac, 0)  # 0 steps is an error, not "the default"
    with pytest.raises(ValueError, match="num_inference_steps"):
        make_solver("ddim", ac, 101)
    with pytest.raises(ValueError, match="timestep_spacing"):
        make_solver("ddim", ac, 10, timestep_spacing="karras")


def test_one_registry_names_every_solver_the_same_everywhere():
    from wrappers.solvers import SOLVER_CHOICES, SOLVER_REGISTRY, scheduler_options, solver_info

    ac = make_alphas_cumprod(100)
    for alias in ("dpmsolver", "DPM", "dpm-solver++", "dpmsolver++"):
        assert solver_info(alias).name == "dpmsolver++"
        assert make_solver(alias, ac).num_steps == 16
    assert make_solver("ddpm", ac).num_steps == 100 == solver_info("ddpm").steps(100)  # every train step
    assert make_solver("ddpm", make_alphas_cumprod(50)).num_steps == 50
    assert set(SOLVER_REGISTRY) == {"ddpm", "ddim", "dpmsolver++"} and "dpmsolver" in SOLVER_CHOICES
    # a checkpoint's scheduler config serves every solver: each takes the keys it knows
    config = {"set_alpha_to_one": True, "steps_offset": 1, "timestep_spacing": "leading"}
    assert scheduler_options("ddpm", config) == {"steps_offset": 1, "timestep_spacing": "leading"}
    assert scheduler_options("ddim", config) == config
    for info in SOLVER_REGISTRY.values():  # every documented option is one the class takes
        import inspect

        params = set(inspect.signature(info.cls.__init__).parameters)
        assert set(info.options) <= params, (info.name, set(info.options) - params)
