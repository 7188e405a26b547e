"""The measurement behind ``bench_rollout.py``: MJX on one device, the sharded worker
and native ``mujoco.rollout`` timed interleaved, and the MJX-vs-native agreement check."""

from __future__ import annotations

import bench_harness as bh
from bench_problems import batch_tree, make_open_loop_fn, make_problem, native_qpos

YNN_ON = "ynn_on"
SHARDED = "mjx_sharded_2dev"
DEADLOCK_NOTE = (
    "mjx_sharded_2dev batches above --sharded-max-call-batch ({}) run as sequential calls of "
    "that size: jaxlib 0.10.2's batched LAPACK Cholesky (lapack_spotrf_ffi -> "
    "ParallelBatchMap) schedules batch chunks on XLA's intra-op pool and blocks on them; "
    "with 2 host devices both pool threads block and the run deadlocks (gdb: all Eigen "
    "workers in BlockingCounter::Wait), observed at 512 rows per device, fine at 256")


class PhysicsBench:
    """One model, initial states and controls; every method timed on them."""

    def __init__(self, args, preset, batches, native_batches, on_gpu, notes, log):
        import jax
        import mujoco
        import mujoco.rollout
        import numpy as np
        from quad_jax.sim.rollout import mjx  # imported quietly there (no Warp notice)

        self.args, self.preset, self.notes, self.log = args, preset, notes, log
        self.batches, self.native_batches, self.on_gpu = batches, native_batches, on_gpu
        self.H = H = preset["horizon"]
        self.robot, d0, self.init_all, self.ctrl_all = make_problem(args.robot, max(batches), H)
        self.m = m = self.robot.mj_model
        self.model = mjx.put_model(m, impl="jax")
        self.data0 = mjx.put_data(m, d0, impl="jax")
        self.ctrl_f32 = np.asarray(self.ctrl_all, np.float32)
        self.mjx_key = f"mjx_{jax.devices()[0].platform}"
        self.pools = {"native_1t": (mujoco.rollout.Rollout(nthread=0), [mujoco.MjData(m)]),
                      "native_2t": (mujoco.rollout.Rollout(nthread=2),
                                    [mujoco.MjData(m) for _ in range(2)])}
        nstate = self.init_all.shape[1]
        self.bufs = {b: (np.empty((b, H, nstate)), np.empty((b, H, m.nsensordata)))
                     for b in native_batches}
        self.sharded = self.ready = None
        self.mjx_jobs, self.mjx_compile = {}, {}

    def model_config(self) -> dict:
        m = self.m
        return dict(nq=m.nq, nv=m.nv, nu=m.nu, timestep=float(m.opt.timestep),
                    solver_iterations=int(m.opt.iterations),
                    ls_iterations=int(m.opt.ls_iterations))

    def native_call(self, name, b, init=None):
        pool, datas = self.pools[name]
        st, sd = self.bufs[b]
        pool.rollout(self.m, datas, self.init_all[:b] if init is None else init,
                     self.ctrl_all[:b], nstep=self.H, state=st, sensordata=sd)

    def compile(self) -> None:
        """Compile (and warm up) MJX at every batch; warm up the native pools."""
        import jax
        import jax.numpy as jnp

        mk = self.mjx_key
        fns = {mk: make_open_loop_fn(self.model),
               f"{mk}_{YNN_ON}": make_open_loop_fn(self.model, ynn="on")}
        self.log("compiling MJX ...")
        for b in self.batches:
            a = (batch_tree(self.data0, b), jnp.asarray(self.ctrl_f32[:b]))
            for key, fn in fns.items():
                if key != mk and (b not in self.preset["ynn_batches"] or self.on_gpu):
                    continue
                exe, timing = bh.compile_timed(fn, *a)
                jax.block_until_ready(exe(*a))
                self.mjx_jobs[key, b], self.mjx_compile[f"{key}_{b}"] = (exe, a), timing
                self.log(f"  {key} batch {b}: lower {timing['lower_s']:.1f} s compile "
                         f"{timing['compile_s']:.1f} s")
        for name in self.pools:  # warm-up
            for b in self.native_batches:
                self.native_call(name, b)

    def wait_for_sharded(self) -> None:
        """Wait until the sharded worker (if any) has compiled and reports ready."""
        if self.sharded is None:
            return
        try:
            self.ready = self.sharded.read("ready")
            self.log(f"  sharded worker ready on {self.ready['devices']}")
        except RuntimeError as err:
            self.notes.append(f"sharded worker failed: {err}")
            self.drop_sharded()

    def drop_sharded(self) -> None:
        if self.sharded is not None:
            self.sharded.kill()
            self.sharded = None

    def sample(self, meth, b, min_time):
        """One timing sample ``(wall, cpu)`` of ``meth`` at batch ``b``, or None."""
        import jax

        if meth.startswith(self.mjx_key):
            if (meth, b) not in self.mjx_jobs:
                return None
            exe, a = self.mjx_jobs[meth, b]
            return bh.time_call(lambda: jax.block_until_ready(exe(*a)), min_time)
        if meth.startswith(SHARDED):
            variant = YNN_ON if meth.endswith(YNN_ON) else "library"
            r = self.ready or {}
            if (self.sharded is None or b not in r.get("shardable_batches", [])
                    or (variant == YNN_ON and b not in r.get("ynn_on_batches", []))):
                return None
            try:
                self.sharded.send(f"run {b} {min_time} {variant}")
                r = self.sharded.read("run", timeout=600)
                return r["wall_s"], r["cpu_s"]
            except (RuntimeError, OSError) as err:
                self.notes.append(f"sharded worker failed at batch {b}: {err}")
                self.drop_sharded()
                return None
        if b not in self.native_batches:
            return None
        return bh.time_call(lambda: self.native_call(meth, b), min_time)

    def measure(self) -> dict:
        """The timed runs (batch by batch, method order rotated every repeat), summarised."""
        mk, reps, min_time = self.mjx_key, self.preset["repeats"], self.preset["min_time"]
        methods = [mk, f"{mk}_{YNN_ON}", SHARDED, f"{SHARDED}_{YNN_ON}", "native_1t",
                   "native_2t"]
        samples = {k: {b: [] for b in self.batches} for k in methods}
        self.log(f"timing physics: batches {self.batches}, horizon {self.H}, {reps} repeats ...")
        for rep in range(reps):
            k = rep % len(methods)
            for b in self.batches:
                for meth in methods[k:] + methods[:k]:
                    smp = self.sample(meth, b, min_time)
                    if smp is not None:
                        samples[meth][b].append(smp)
            self.log(f"  repeat {rep + 1}/{reps} done")
        physics = summarise(samples, self.batches, self.H, mk)
        physics["compile"] = {"mjx_1dev": self.mjx_compile,
                              SHARDED: (self.ready or {}).get("compile", {})}
        if self.ready:
            physics["sharded_devices"] = self.ready["devices"]
            physics["sharded_call_batch"] = self.ready["call_batch"]
            if any(int(b) != cb for b, cb in self.ready["call_batch"].items()):
                self.notes.append(DEADLOCK_NOTE.format(self.args.sharded_max_call_batch))
        physics["agreement"] = self.agreement()
        return physics

    def agreement(self) -> dict:
        """MJX (float32) vs native (float64) qpos from the same states and controls.

        (a) from the benchmarked nominal state. Its feet are exactly at the contact
        threshold (dist ~1e-17): in float32 MJX rounds dist to ~-2e-8 and activates the
        foot contacts on step 1 while native MuJoCo (float64) does not, so (b) repeats
        the check with the base 1 mm lower (all feet unambiguously in contact)."""
        import jax.numpy as jnp
        import mujoco
        import numpy as np
        from quad_jax.sim.rollout import mjx  # imported quietly there (no Warp notice)

        m, H, robot = self.m, self.H, self.robot
        bc = min(16, min(self.native_batches[-1], max(self.batches)))
        bc = max(b for b in self.batches if b <= bc)
        exe, _ = self.mjx_jobs[self.mjx_key, bc]
        k = min(self.preset["check_steps"], H)
        zadr = robot.base_qpos_adr[1] if robot.spec.base_joints == "planar" \
            else robot.base_qpos_adr[2]
        out = {"batch": bc, "check_step": k, "horizon": H,
               "note": "MJX float32 vs native float64, same controls; the system is "
                       "chaotic (legs flail under open-loop torques), so differences "
                       "grow with the horizon"}
        for label, dz in (("nominal", 0.0), ("lowered_1mm", -1e-3)):
            d_init = robot.make_data()
            d_init.qpos[zadr] += dz
            mujoco.mj_forward(m, d_init)
            s0 = np.empty(self.init_all.shape[1])
            mujoco.mj_getState(m, d_init, s0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            a = (batch_tree(mjx.put_data(m, d_init, impl="jax"), bc),
                 jnp.asarray(self.ctrl_f32[:bc]))
            qf, _, qtraj = (np.asarray(x, np.float64) for x in exe(*a))
            self.native_call("native_2t", bc, np.ascontiguousarray(np.tile(s0, (bc, 1))))
            st = self.bufs[bc][0]
            q_1, q_k, q_H = (native_qpos(m, st[:, i]) for i in (0, k - 1, H - 1))
            out[label] = {
                "base_height_start": float(d_init.qpos[zadr]),
                "max_abs_qpos_diff_step_1": float(np.max(np.abs(qtraj[:, 0] - q_1))),
                "max_abs_qpos_diff_at_check_step": float(np.max(np.abs(qtraj[:, k - 1] - q_k))),
                "max_abs_qpos_diff_at_horizon": float(np.max(np.abs(qf - q_H))),
                "median_abs_qpos_diff_at_horizon": float(np.median(np.abs(qf - q_H))),
                "base_height_end_native_mean": float(np.mean(q_H[:, zadr])),
                "base_height_end_mjx_mean": float(np.mean(qf[:, zadr])),
                "native_contacts_start": int(d_init.ncon),
            }
            if label == "nominal":
                qf_nominal = qf
        if self.sharded is not None and bc in self.ready["shardable_batches"]:
            self.sharded.send(f"check {bc}")
            qs = np.asarray(self.sharded.read("check", timeout=600)["final_qpos"])
            out["max_abs_final_qpos_diff_sharded_vs_single_device"] = float(
                np.max(np.abs(qs - qf_nominal)))
        return out

    def close(self) -> None:
        if self.sharded is not None:
            self.sharded.close()
            self.sharded = None
        for pool, _ in self.pools.values():
            pool.close()


def summarise(samples, batches, H, mjx_key) -> dict:
    """Per method and batch :func:`bench_harness.steps_entry`, the ratios to native_2t
    (medians and best-of) and the YNN-off speed-ups."""
    physics = {"horizon": H, "batches": batches, "mjx_key": mjx_key, "methods": {}}
    for meth, per in samples.items():
        physics["methods"][meth] = {str(b): bh.steps_entry(per[b], b, H)
                                    for b in batches if per[b]}
    meths = physics["methods"]
    for stat in ("median", "best"):
        physics["ratios_vs_native_2t" + ("" if stat == "median" else "_best")] = {
            meth: {str(b): meths[meth][str(b)][f"{stat}_steps_per_s"]
                   / meths["native_2t"][str(b)][f"{stat}_steps_per_s"]
                   for b in batches if str(b) in meths["native_2t"] and str(b) in meths[meth]}
            for meth in meths}
    physics["ynn_off_speedup"] = {  # library (YNN fusions off) / XLA's choice (on)
        meth: {str(b): meths[meth][str(b)]["median_steps_per_s"]
               / meths[f"{meth}_{YNN_ON}"][str(b)]["median_steps_per_s"]
               for b in batches if str(b) in meths[f"{meth}_{YNN_ON}"] and str(b) in meths[meth]}
        for meth in (mjx_key, SHARDED)}
    return physics


def agreement_text(a: dict) -> str:
    lines = [f"- Agreement from the {label} state (batch {a['batch']}): max |qpos MJX - native| "
             f"{a[label]['max_abs_qpos_diff_step_1']:.1e} after step 1, "
             f"{a[label]['max_abs_qpos_diff_at_check_step']:.1e} at step {a['check_step']}, "
             f"{a[label]['max_abs_qpos_diff_at_horizon']:.1e} at step {a['horizon']}"
             for label in ("nominal", "lowered_1mm")]
    if "max_abs_final_qpos_diff_sharded_vs_single_device" in a:
        lines.append("- Sharded vs 1-device MJX final qpos: max diff "
                     f"{a['max_abs_final_qpos_diff_sharded_vs_single_device']:.1e}")
    return "\n".join(lines)
