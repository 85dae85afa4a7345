"""XLA's CPU settings that the hystjax command and the test suite select (hystjax.xla_cpu)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hystjax.xla_cpu import (
    ELEMENTAL_EMITTER,
    ELEMENTAL_EMITTER_JAXLIB,
    SEQUENTIAL_SCHEDULE,
    cpu_flags,
    prefer_cpu_flags,
)

TESTED = ELEMENTAL_EMITTER_JAXLIB[0]


def test_the_flags_are_added_once_and_a_users_choice_is_kept():
    both = f"{SEQUENTIAL_SCHEDULE} {ELEMENTAL_EMITTER}"
    env = {}
    assert prefer_cpu_flags(env, jaxlib_version=TESTED) == (SEQUENTIAL_SCHEDULE, ELEMENTAL_EMITTER)
    assert env["XLA_FLAGS"] == both
    assert prefer_cpu_flags(env, jaxlib_version=TESTED) == () and env["XLA_FLAGS"] == both
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    assert prefer_cpu_flags(env, jaxlib_version=TESTED)
    assert env["XLA_FLAGS"] == f"--xla_force_host_platform_device_count=2 {both}"
    env = {"XLA_FLAGS": "--xla_cpu_enable_concurrency_optimized_scheduler=true"}
    assert prefer_cpu_flags(env, jaxlib_version=TESTED) == (ELEMENTAL_EMITTER,)
    assert env["XLA_FLAGS"] == f"--xla_cpu_enable_concurrency_optimized_scheduler=true {ELEMENTAL_EMITTER}"
    env = {"XLA_FLAGS": "--xla_cpu_use_fusion_emitters=true"}
    assert prefer_cpu_flags(env, jaxlib_version=TESTED) == (SEQUENTIAL_SCHEDULE,)


def test_the_emitter_flag_is_left_out_on_a_jaxlib_it_was_not_measured_on():
    """XLA stops the process on a flag it does not know, and is retiring the elemental emitter."""
    assert cpu_flags((99, 0)) == (SEQUENTIAL_SCHEDULE,)
    assert cpu_flags(TESTED) == (SEQUENTIAL_SCHEDULE, ELEMENTAL_EMITTER)
    env = {}
    assert prefer_cpu_flags(env, jaxlib_version=(99, 0)) == (SEQUENTIAL_SCHEDULE,)
    assert env["XLA_FLAGS"] == SEQUENTIAL_SCHEDULE


def test_xla_accepts_the_flags_of_the_installed_jaxlib():
    """XLA stops the process on a flag it does not know; a computation with the flags set runs."""
    code = "import jax.numpy as jnp; print(float(jnp.arange(3.0).sum()))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False,
                         env={"XLA_FLAGS": " ".join(cpu_flags()), "PATH": ""}, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "3.0"


def _nwl_after_600_steps() -> dict:
    """The nwl preset's state after 600 steps (about one orbit), as lists."""
    import jax

    from hystjax import presets, simulator

    sc = presets.build(presets.get("nwl"))
    final = jax.jit(simulator.advance, static_argnums=(1, 3))(
        sc.params, sc.config, sc.initial_state(), 600)
    return {"omega": final.omega.tolist(), "q": final.q.tolist(), "b": final.rods.b.tolist(),
            "work": float(final.work)}


@pytest.mark.slow
@pytest.mark.skipif(ELEMENTAL_EMITTER not in os.environ.get("XLA_FLAGS", ""),
                    reason="the elemental emitter is not selected in this session (conftest)")
def test_the_elemental_emitter_agrees_with_xlas_default_to_rounding():
    """600 steps (about one orbit) of the nwl preset compiled in this session, with the
    elemental emitter that conftest selects, and in a process with XLA's default emitter: the
    same state to 1e-11 relative. The two round differently in the last bits (measured below
    1e-13 here); a kernel that computed something else would differ at 1e-3 or more."""
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); import json, jax; "
            "jax.config.update('jax_enable_x64', True); "
            "from test_xla_cpu import _nwl_after_600_steps; print(json.dumps(_nwl_after_600_steps()))")
    env = {**os.environ, "XLA_FLAGS": SEQUENTIAL_SCHEDULE, "JAX_PLATFORMS": "cpu"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=False, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    default = json.loads(out.stdout.strip().splitlines()[-1])
    elemental = _nwl_after_600_steps()
    for key in ("omega", "q", "b", "work"):
        a, b = np.asarray(default[key]), np.asarray(elemental[key])
        np.testing.assert_allclose(b, a, rtol=1e-11, atol=1e-11 * np.max(np.abs(a)), err_msg=key)
