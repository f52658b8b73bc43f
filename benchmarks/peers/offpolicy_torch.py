#!/usr/bin/python3
"""PyTorch CPU peer of remarl-bench-offpolicy (issue 14, item 5), one thread.

The same workload as the C++ benchmark, written the way a careful PyTorch user would write it, so
that the C++ figures can be read as ratios against it: FACMAC and MADDPG train iterations at
K = 1 and K = 2 recursion levels, and the exploration act call, on HalfCheetah-2x3 sizes.

Run (Debian 12: `apt-get install python3-torch libopenblas0-pthread`; use the system interpreter,
since a pyenv `python3` on PATH lacks Debian's packages):

    /usr/bin/python3 benchmarks/peers/offpolicy_torch.py                  # all cases
    /usr/bin/python3 benchmarks/peers/offpolicy_torch.py --cases facmac_k1,act --repeats 9
    /usr/bin/python3 benchmarks/peers/offpolicy_torch.py --check          # correctness checks only

One thread, pinned: OMP_NUM_THREADS, OPENBLAS_NUM_THREADS, MKL_NUM_THREADS and
NUMEXPR_NUM_THREADS are set to 1 before torch is imported, then torch.set_num_threads(1) and
torch.set_num_interop_threads(1). The script prints the BLAS torch dispatches its products to
(libblas.so.3; with only Debian's reference `libblas3` installed every product runs on netlib's
unblocked Fortran loops, so install `libopenblas0-pthread`, which takes over the alternative).

Workload (sizes of mujoco:HalfCheetah-2x3; float32 throughout)
-----------------------------------------------------------------
N = 2 agents, observation 12, state 17, action 3; batch B = 100 transitions drawn uniformly
(torch.randint from a seeded torch.Generator) from a preallocated replay of 100 000 transitions
(obs, state, joint action, reward, next obs, next state, terminated), gathered with
index_select(out=...) into preallocated batch tensors.

Networks (ReLU, the paper's 400-300 MLPs):
  actor mu, shared by the agents:   o (12) -> 400 -> 300 -> 3 -> tanh
  FACMAC utility Q_i, shared:       [o_i; a_i] (15) -> 400 -> 300 -> 1
  QMIX mixer (E = 64, hypernet 64): W1 = |Linear(17,64) ReLU Linear(64, 64 N)|, b1 = Linear(17,64),
                                    W2 = |Linear(17,64) ReLU Linear(64,64)|,
                                    V = Linear(17,64) ReLU Linear(64,1);
                                    Q_tot = ELU(q W1 + b1) W2 + V   (q the 1 x N utilities)
  MADDPG centralised critic Q:      [s; a_1; a_2] (23) -> 400 -> 300 -> 1
Target copies of actor, critic (and mixer). Adam (lr 1e-3, eps 0.01) for the actor and for the
critic (+ mixer); grad-norm clip 0.5 on each; gamma 0.99; Polyak tau 0.001 on every target after
each iteration; action regulariser 1e-3 * mean(mu^2).

One iteration
  1. sample a batch;
  2. critic step: y = r + gamma (1 - terminated) Q'(next, mu'(o')) under no_grad (FACMAC:
     Q_tot'(s', {Q_i'(o_i', mu'(o_i'))}); MADDPG: Q'(s', mu'(o_1'), mu'(o_2'))); loss
     mean (y - Q(s, buffer actions))^2; backward; clip; Adam step;
  3. actor level 1
       FACMAC: loss -mean_b Q_tot(s, {Q_i(o_i, mu(o_i))}) + reg (every agent's action from mu);
       MADDPG: for each agent i the joint action a_i = mu(o_i) (grad), a_j = buffer (j != i); all
               N*B joint actions in one batched critic pass; loss -mean over i, b of Q + reg;
     backward into the actor's parameters only (loss.backward(inputs=actor parameters): no
     critic weight gradients are formed), clip, one Adam step;
  4. K = 2: keep the pre-update actor parameters and Adam state (preallocated copies); after
     level 1, a^(1) = mu^(1)(o) under no_grad; restore parameters and Adam state; level 2 is the
     level-1 step with a_j = a_j^(1) for j != i, for each agent i (FACMAC too: N*B joint actions,
     i.e. N*N*B utility rows, in one batched critic pass); level 2's result is the new actor;
  5. Polyak update of all targets (torch._foreach_mul_ / _foreach_add_).
Act: 64 env copies x 2 agents, mu(o) under no_grad, + N(0, 0.1^2) noise (torch.randn(out=...)),
clamp_ to [-1, 1].

FLOP counting rule (the C++ benchmark should count the same way)
-----------------------------------------------------------------
Only dense (Linear) layers are counted; a layer of in -> out applied to `rows` rows costs
  forward            2 * rows * in * out
  weight gradient    2 * rows * in * out   if the pass trains that layer's parameters
  input gradient     2 * rows * in * out   if anything before that layer needs a gradient
                                           (counted with the layer's full input width even when
                                           only part of it, e.g. the action columns, is needed)
so a backward that needs both gradients costs 2x its forward. Per pass:
  - critic step: target networks forward only; online critic (and mixer) forward + weight
    gradients + input gradients of every layer but the first (their inputs are data: o, a, s);
  - actor level: actor forward + weight gradients + input gradients of layers >= 1; critic
    forward + input gradients of every layer (the action enters the first layer), no weight
    gradients; the mixer's hypernets are forward only (they see only s, and mixer parameters are
    not trained by the actor step); level 2 adds one actor forward for a^(1);
  - rows: actor N*B = 200 (mu of every agent once per level); FACMAC utilities N*B (critic step,
    targets, level 1) and N*N*B = 400 (level 2); mixer hypernets once per distinct state, B = 100
    (broadcast over the N joint actions at level 2); MADDPG critic B (critic step), N*B (levels);
  - not counted: biases, activations, the mixer's batched 1xN by NxE and 1xE by Ex1 products
    (2*B*N*E + 2*B*E per mix, < 0.1 % here), losses, clipping, Adam, Polyak, sampling.
The script prints each case's FLOPs per iteration, the breakdown, and GFLOP/s = FLOPs over the
median wall time per iteration.

Timing: every case is warmed up (default 30 iterations, which also creates the Adam state), then
`--repeats` repeats of `--iters` iterations are timed with time.perf_counter; the repeats of all
cases are interleaved round-robin so that a change in machine load hits every case alike. Printed:
median ms per iteration and the min-max spread over repeats, the thread CPU time per iteration
(time.thread_time; lower than wall time when the machine is shared), FLOPs, and GFLOP/s per
wall second and per CPU second (on a quiet machine the two agree; on a shared one read the CPU
figures). If the project's `remarl-bench-nn` is built (default path
build/benchmarks/nn/remarl-bench-nn, or --fma-peak-bin), its one-core FMA peak is measured before
and after the run (the start-up figure and the BM_FmaPeak case, per CPU second), and every
GFLOP/s is also given as a fraction of the best of those figures.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import copy  # noqa: E402
import ctypes  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
from torch import nn  # noqa: E402

torch.set_num_threads(1)
torch.set_num_interop_threads(1)


@dataclass(frozen=True)
class Config:
    n_agents: int = 2
    obs_dim: int = 12
    state_dim: int = 17
    act_dim: int = 3
    batch: int = 100
    capacity: int = 100_000
    hidden: tuple = (400, 300)
    embed: int = 64  # QMIX mixing_embed_dim
    hyper: int = 64  # hypernet_embed
    gamma: float = 0.99
    tau: float = 0.001
    lr: float = 1e-3
    adam_eps: float = 0.01
    clip: float = 0.5
    reg: float = 1e-3
    act_envs: int = 64
    noise: float = 0.1


# ----------------------------------------------------------------------------------------------
# Networks


def mlp(sizes, out_act=None):
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i + 2 < len(sizes):
            layers.append(nn.ReLU())
    if out_act is not None:
        layers.append(out_act)
    return nn.Sequential(*layers)


class QMixer(nn.Module):
    """QMIX monotonic mixer with two-layer hypernets (FACMAC's QMixer, hypernet_layers = 2)."""

    def __init__(self, n_agents, state_dim, embed, hyper):
        super().__init__()
        self.n, self.e = n_agents, embed
        self.hyper_w1 = mlp([state_dim, hyper, embed * n_agents])
        self.hyper_b1 = nn.Linear(state_dim, embed)
        self.hyper_w2 = mlp([state_dim, hyper, embed])
        self.v = mlp([state_dim, embed, 1])

    def forward(self, q, s):
        """q: (..., B, N) utilities, s: (B, S) states -> Q_tot (..., B).

        The hypernets run once on the B states and are broadcast over any leading dimensions of
        q (the N joint actions of a level >= 2)."""
        b = s.shape[0]
        w1 = self.hyper_w1(s).abs().view(b, self.n, self.e)
        b1 = self.hyper_b1(s).view(b, 1, self.e)
        w2 = self.hyper_w2(s).abs().view(b, self.e, 1)
        v = self.v(s).view(b, 1, 1)
        hidden = F.elu(torch.matmul(q.unsqueeze(-2), w1) + b1)  # (..., B, 1, E)
        return (torch.matmul(hidden, w2) + v).view(q.shape[:-1])


def linear_shapes(module):
    return [(m.in_features, m.out_features) for m in module.modules() if isinstance(m, nn.Linear)]


# ----------------------------------------------------------------------------------------------
# FLOP counting (see the module docstring for the rule)


def dense_flops(shapes, rows, wgrad=False, xgrad="none"):
    """FLOPs of one pass of the Linear layers `shapes` over `rows` rows.

    xgrad: "none" (no input gradients), "hidden" (every layer but the first), "all"."""
    total = 0
    for idx, (i, o) in enumerate(shapes):
        mac = rows * i * o
        total += 2 * mac
        if wgrad:
            total += 2 * mac
        if xgrad == "all" or (xgrad == "hidden" and idx > 0):
            total += 2 * mac
    return total


def mixer_flops(mixer, rows, wgrad=False, xgrad="none"):
    return sum(
        dense_flops(linear_shapes(h), rows, wgrad, xgrad)
        for h in (mixer.hyper_w1, mixer.hyper_b1, mixer.hyper_w2, mixer.v)
    )


# ----------------------------------------------------------------------------------------------
# Replay buffer


class Replay:
    """Preallocated transitions; uniform sampling into preallocated batch tensors."""

    def __init__(self, cfg: Config, gen: torch.Generator):
        c, n = cfg.capacity, cfg.n_agents
        self.gen, self.capacity = gen, c
        self.obs = torch.randn(c, n, cfg.obs_dim, generator=gen)
        self.state = torch.randn(c, cfg.state_dim, generator=gen)
        self.act = torch.rand(c, n, cfg.act_dim, generator=gen).mul_(2).sub_(1)
        self.rew = torch.randn(c, generator=gen)
        self.next_obs = torch.randn(c, n, cfg.obs_dim, generator=gen)
        self.next_state = torch.randn(c, cfg.state_dim, generator=gen)
        self.term = (torch.rand(c, generator=gen) < 0.001).float()
        self.fields = ("obs", "state", "act", "rew", "next_obs", "next_state", "term")
        self.idx = torch.empty(cfg.batch, dtype=torch.long)
        self.out = {f: getattr(self, f)[: cfg.batch].clone() for f in self.fields}

    def sample(self):
        torch.randint(0, self.capacity, self.idx.shape, generator=self.gen, out=self.idx)
        for f in self.fields:
            torch.index_select(getattr(self, f), 0, self.idx, out=self.out[f])
        return self.out

    def nbytes_per_transition(self):
        return sum(getattr(self, f)[0].numel() * 4 for f in self.fields)


# ----------------------------------------------------------------------------------------------
# Learners


class OffPolicyBench:
    """Shared parts: actor, targets, optimisers, K-level actor update, Polyak update."""

    def __init__(self, cfg: Config, seed: int, adam_foreach: bool):
        self.cfg = cfg
        self.gen = torch.Generator().manual_seed(seed)
        torch.manual_seed(seed)
        self.replay = Replay(cfg, self.gen)
        self.actor = mlp([cfg.obs_dim, *cfg.hidden, cfg.act_dim], nn.Tanh())
        self.target_actor = self._target(self.actor)
        self.actor_params = list(self.actor.parameters())
        self.actor_opt = torch.optim.Adam(
            self.actor_params, lr=cfg.lr, eps=cfg.adam_eps, foreach=adam_foreach
        )
        n = cfg.n_agents
        # eye[i, 0, j, 0] is True where agent j of joint action i is the one acting through mu.
        self.eye = torch.eye(n, dtype=torch.bool).view(n, 1, n, 1)
        self._snapshot = None
        self.full_backward = False
        # act case inputs
        self.act_obs = torch.randn(cfg.act_envs, n, cfg.obs_dim, generator=self.gen)
        self.act_noise = torch.empty(cfg.act_envs, n, cfg.act_dim)

    @staticmethod
    def _target(net):
        t = copy.deepcopy(net)
        for p in t.parameters():
            p.requires_grad_(False)
        return t

    def _finish_init(self, online, targets):
        self.online_params = [p for net in online for p in net.parameters()]
        self.target_params = [p for net in targets for p in net.parameters()]
        assert len(self.online_params) == len(self.target_params)

    # --- pieces -------------------------------------------------------------------------------

    def critic_step(self, batch):
        loss = self.critic_loss(batch)
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(self.critic_params, self.cfg.clip)
        self.critic_opt.step()
        return loss

    def actor_step(self, batch, others):
        """One actor level: others is None (level 1's actions of the other agents: FACMAC the
        current actor, MADDPG the buffer) or the level-(k-1) actions (B, N, act)."""
        mu = self.actor(batch["obs"])  # (B, N, act), every agent's action once
        q = self.joint_q(batch, mu, others)
        loss = -q.mean() + self.cfg.reg * mu.square().mean()
        self.actor_opt.zero_grad(set_to_none=True)
        if self.full_backward:  # what FACMAC's code does: critic and mixer dW formed and dropped
            loss.backward()
        else:
            loss.backward(inputs=self.actor_params)  # actor gradients only; no critic dW
        nn.utils.clip_grad_norm_(self.actor_params, self.cfg.clip)
        self.actor_opt.step()
        return loss

    def _joint_actions(self, mu, others):
        """(N, B, N, act): joint action i has agent i's action from mu, the others from others."""
        return torch.where(self.eye, mu.unsqueeze(0), others.unsqueeze(0))

    def _save_actor(self):
        """Copy the actor's parameters and Adam state into preallocated tensors."""
        st = self.actor_opt.state
        if not st:  # before the first Adam step: there is no state yet, restore clears it
            self._snapshot_empty = True
            self._params0 = [p.detach().clone() for p in self.actor_params]
            return
        self._snapshot_empty = False
        with torch.no_grad():
            if self._snapshot is None:
                self._snapshot = [
                    (p, p.detach().clone(), {k: v.clone() for k, v in st[p].items()})
                    for p in self.actor_params
                ]
            else:
                for p, p0, s0 in self._snapshot:
                    p0.copy_(p)
                    for k, v in st[p].items():
                        s0[k].copy_(v)

    def _restore_actor(self):
        st = self.actor_opt.state
        with torch.no_grad():
            if self._snapshot_empty:
                for p, p0 in zip(self.actor_params, self._params0):
                    p.copy_(p0)
                st.clear()
                return
            for p, p0, s0 in self._snapshot:
                p.copy_(p0)
                for k, v in st[p].items():
                    v.copy_(s0[k])

    @torch.no_grad()
    def polyak(self):
        torch._foreach_mul_(self.target_params, 1.0 - self.cfg.tau)
        torch._foreach_add_(self.target_params, self.online_params, alpha=self.cfg.tau)

    # --- cases --------------------------------------------------------------------------------

    def iteration(self, k):
        batch = self.replay.sample()
        self.critic_step(batch)
        if k == 1:
            self.actor_step(batch, None)
        else:
            assert k == 2
            self._save_actor()
            self.actor_step(batch, None)
            with torch.no_grad():
                a1 = self.actor(batch["obs"])
            self._restore_actor()
            self.actor_step(batch, a1)
        self.polyak()

    @torch.no_grad()
    def act(self):
        a = self.actor(self.act_obs)
        torch.randn(self.act_noise.shape, generator=self.gen, out=self.act_noise)
        return a.add_(self.act_noise, alpha=self.cfg.noise).clamp_(-1.0, 1.0)

    def act_flops(self):
        return dense_flops(linear_shapes(self.actor), self.cfg.act_envs * self.cfg.n_agents)


class Facmac(OffPolicyBench):
    name = "facmac"

    def __init__(self, cfg, seed=1, adam_foreach=True):
        super().__init__(cfg, seed, adam_foreach)
        self.critic = mlp([cfg.obs_dim + cfg.act_dim, *cfg.hidden, 1])
        self.mixer = QMixer(cfg.n_agents, cfg.state_dim, cfg.embed, cfg.hyper)
        self.target_critic = self._target(self.critic)
        self.target_mixer = self._target(self.mixer)
        self.critic_params = list(self.critic.parameters()) + list(self.mixer.parameters())
        self.critic_opt = torch.optim.Adam(
            self.critic_params, lr=cfg.lr, eps=cfg.adam_eps, foreach=adam_foreach
        )
        self._finish_init(
            [self.actor, self.critic, self.mixer],
            [self.target_actor, self.target_critic, self.target_mixer],
        )

    def critic_loss(self, b):
        g = self.cfg.gamma
        with torch.no_grad():
            a2 = self.target_actor(b["next_obs"])
            q2 = self.target_critic(torch.cat((b["next_obs"], a2), -1)).squeeze(-1)
            y = b["rew"] + g * (1.0 - b["term"]) * self.target_mixer(q2, b["next_state"])
        q = self.critic(torch.cat((b["obs"], b["act"]), -1)).squeeze(-1)  # (B, N)
        return F.mse_loss(self.mixer(q, b["state"]), y)

    def joint_q(self, b, mu, others):
        if others is None:  # FACMAC's centralised gradient: every agent acts through mu
            q = self.critic(torch.cat((b["obs"], mu), -1)).squeeze(-1)  # (B, N)
        else:  # N joint actions in one batched pass: (N, B, N, obs+act) -> (N, B, N)
            n = self.cfg.n_agents
            obs = b["obs"].unsqueeze(0).expand(n, -1, -1, -1)
            q = self.critic(torch.cat((obs, self._joint_actions(mu, others)), -1)).squeeze(-1)
        return self.mixer(q, b["state"])

    def flops(self, k):
        n, bs = self.cfg.n_agents, self.cfg.batch
        actor, critic = linear_shapes(self.actor), linear_shapes(self.critic)
        rows = n * bs
        parts = {
            "critic step, targets": dense_flops(actor, rows)
            + dense_flops(critic, rows)
            + mixer_flops(self.mixer, bs),
            "critic step, online": dense_flops(critic, rows, True, "hidden")
            + mixer_flops(self.mixer, bs, True, "hidden"),
            "actor level 1": dense_flops(actor, rows, True, "hidden")
            + dense_flops(critic, rows, False, "all")
            + mixer_flops(self.mixer, bs),
        }
        if k == 2:
            parts["actor level 2"] = (
                dense_flops(actor, rows)  # a^(1)
                + dense_flops(actor, rows, True, "hidden")
                + dense_flops(critic, n * rows, False, "all")
                + mixer_flops(self.mixer, bs)
            )
        return parts


class Maddpg(OffPolicyBench):
    name = "maddpg"

    def __init__(self, cfg, seed=1, adam_foreach=True):
        super().__init__(cfg, seed, adam_foreach)
        self.critic = mlp([cfg.state_dim + cfg.n_agents * cfg.act_dim, *cfg.hidden, 1])
        self.target_critic = self._target(self.critic)
        self.critic_params = list(self.critic.parameters())
        self.critic_opt = torch.optim.Adam(
            self.critic_params, lr=cfg.lr, eps=cfg.adam_eps, foreach=adam_foreach
        )
        self._finish_init([self.actor, self.critic], [self.target_actor, self.target_critic])

    def critic_loss(self, b):
        g, bs = self.cfg.gamma, self.cfg.batch
        with torch.no_grad():
            a2 = self.target_actor(b["next_obs"]).view(bs, -1)
            q2 = self.target_critic(torch.cat((b["next_state"], a2), -1)).squeeze(-1)
            y = b["rew"] + g * (1.0 - b["term"]) * q2
        q = self.critic(torch.cat((b["state"], b["act"].view(bs, -1)), -1)).squeeze(-1)
        return F.mse_loss(q, y)

    def joint_q(self, b, mu, others):
        n, bs = self.cfg.n_agents, self.cfg.batch
        if others is None:
            others = b["act"]  # level 1: the other agents' buffer actions
        joint = self._joint_actions(mu, others).reshape(n, bs, -1)  # (N, B, N*act)
        state = b["state"].unsqueeze(0).expand(n, -1, -1)
        return self.critic(torch.cat((state, joint), -1)).squeeze(-1)  # (N, B)

    def flops(self, k):
        n, bs = self.cfg.n_agents, self.cfg.batch
        actor, critic = linear_shapes(self.actor), linear_shapes(self.critic)
        parts = {
            "critic step, targets": dense_flops(actor, n * bs) + dense_flops(critic, bs),
            "critic step, online": dense_flops(critic, bs, True, "hidden"),
            "actor level 1": dense_flops(actor, n * bs, True, "hidden")
            + dense_flops(critic, n * bs, False, "all"),
        }
        if k == 2:
            parts["actor level 2"] = (
                dense_flops(actor, n * bs)
                + dense_flops(actor, n * bs, True, "hidden")
                + dense_flops(critic, n * bs, False, "all")
            )
        return parts


# ----------------------------------------------------------------------------------------------
# Checks


def run_checks(cfg):
    """Light correctness checks of the pieces the timing relies on."""
    torch.manual_seed(0)
    ok = True

    def report(name, cond):
        nonlocal ok
        ok &= bool(cond)
        print(f"  {'ok  ' if cond else 'FAIL'} {name}")

    for cls in (Facmac, Maddpg):
        m = cls(cfg, seed=3)
        b = m.replay.sample()
        # backward(inputs=actor) gives the same actor gradient as a full backward
        mu = m.actor(b["obs"])
        loss = -m.joint_q(b, mu, None).mean() + cfg.reg * mu.square().mean()
        g_full = torch.autograd.grad(loss, m.actor_params + m.critic_params, retain_graph=True)
        m.actor_opt.zero_grad(set_to_none=True)
        for p in m.critic_params:
            p.grad = None
        loss.backward(inputs=m.actor_params)
        same = all(
            torch.allclose(p.grad, g, rtol=1e-5, atol=1e-7)
            for p, g in zip(m.actor_params, g_full)
        )
        report(f"{cls.name}: backward(inputs=actor) equals the full actor gradient", same)
        report(
            f"{cls.name}: no critic gradient formed by the actor step",
            all(p.grad is None for p in m.critic_params),
        )
        # level 2 with others = level-1's own current actions reduces to level 1 for FACMAC
        if cls is Facmac:
            with torch.no_grad():
                a_now = m.actor(b["obs"])
                q1 = m.joint_q(b, a_now, None)
                q2 = m.joint_q(b, a_now, a_now)  # (N, B), every joint action equals mu
            report("facmac: joint actions with others = mu reproduce level 1's Q_tot",
                   torch.allclose(q2, q1.expand_as(q2), rtol=1e-5, atol=1e-6))
        # restore returns parameters and Adam state exactly
        m.iteration(1)
        m._save_actor()
        before = [p.detach().clone() for p in m.actor_params]
        st_before = [{k: v.clone() for k, v in m.actor_opt.state[p].items()} for p in m.actor_params]
        m.actor_step(b, None)
        m._restore_actor()
        same = all(torch.equal(p, q) for p, q in zip(m.actor_params, before)) and all(
            torch.equal(m.actor_opt.state[p][k], s[k])
            for p, s in zip(m.actor_params, st_before)
            for k in s
        )
        report(f"{cls.name}: restore returns actor parameters and Adam state bit-exactly", same)
        # Polyak: target <- (1 - tau) target + tau online
        t0 = [p.detach().clone() for p in m.target_params]
        m.polyak()
        exp = [(1 - cfg.tau) * t + cfg.tau * p.detach() for t, p in zip(t0, m.online_params)]
        report(f"{cls.name}: Polyak update", all(
            torch.allclose(t, e, rtol=1e-6, atol=1e-7) for t, e in zip(m.target_params, exp)))
        m.iteration(2)
        report(f"{cls.name}: K = 2 iteration runs, parameters finite",
               all(torch.isfinite(p).all() for p in m.online_params))
    a = Facmac(cfg, seed=4).act()
    report("act: shape (64, 2, 3), within [-1, 1]",
           a.shape == (cfg.act_envs, cfg.n_agents, cfg.act_dim) and a.abs().max() <= 1)
    return ok


# ----------------------------------------------------------------------------------------------
# Machine


def blas_info():
    """What libblas.so.3 (the BLAS torch's products run on) is: OpenBLAS core and config."""
    try:
        lib = ctypes.CDLL("libblas.so.3")
    except OSError:
        return "libblas.so.3 not found"
    try:
        core, config = lib.openblas_get_corename, lib.openblas_get_config
    except AttributeError:
        return "libblas.so.3 is not OpenBLAS (reference BLAS? install libopenblas0-pthread)"
    core.restype = config.restype = ctypes.c_char_p
    return (f"OpenBLAS, core {core().decode()}, {lib.openblas_get_num_threads()} thread(s), "
            f"{config().decode().strip()}")


def cpu_model():
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return "?"


def fma_peak(binary):
    """One core's float32 FMA peak from the project's remarl-bench-nn (GFLOP/s), or None."""
    if binary is None or not Path(binary).exists():
        return None
    try:
        out = subprocess.run(
            [str(binary), "--benchmark_filter=FmaPeak", "--benchmark_format=json"],
            capture_output=True, text=True, check=True, timeout=120,
        ).stdout
        data = json.loads(out)
        case = [b for b in data["benchmarks"] if "FmaPeak" in b["name"]]
        start = float(data["context"]["fma_peak"].split()[0])
        as_case = case[0]["GFLOP/s"] if case else None  # already in GFLOP/s
        return start, as_case, data["context"]["fma_peak"]
    except (OSError, subprocess.SubprocessError, ValueError, KeyError, IndexError):
        return None


def loadavg():
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


# ----------------------------------------------------------------------------------------------
# Timing


def main():
    repo = Path(__file__).resolve().parents[2]
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default="facmac_k1,facmac_k2,maddpg_k1,maddpg_k2,act",
                    help="comma-separated; 'parts' times the pieces of a FACMAC iteration")
    ap.add_argument("--warmup", type=int, default=30, help="iterations before timing")
    ap.add_argument("--iters", type=int, default=0,
                    help="iterations per repeat (0: about --repeat-seconds' worth)")
    ap.add_argument("--repeat-seconds", type=float, default=1.0)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--no-foreach-adam", action="store_true",
                    help="torch.optim.Adam's single-tensor path instead of foreach")
    ap.add_argument("--full-backward", action="store_true",
                    help="actor steps call plain loss.backward() (also forming the critic's and "
                         "mixer's weight gradients, as FACMAC's code does); FLOPs are still "
                         "counted by the rule, i.e. without that extra work")
    ap.add_argument("--fma-peak-bin", default=str(repo / "build/benchmarks/nn/remarl-bench-nn"))
    ap.add_argument("--check", action="store_true", help="run the correctness checks and exit")
    ap.add_argument("--profile", metavar="CASE",
                    help="after warm-up, print torch.profiler's operator table for 20 iterations "
                         "of CASE (where the time goes) and exit")
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    cfg = Config()

    if args.check:
        raise SystemExit(0 if run_checks(cfg) else 1)

    print(f"torch {torch.__version__}, threads {torch.get_num_threads()} "
          f"(interop {torch.get_num_interop_threads()}), "
          f"OMP/OPENBLAS/MKL_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    print(f"BLAS: {blas_info()}")
    load_start = loadavg()
    print(f"CPU: {cpu_model()}; load average at start {load_start}")
    peak0 = fma_peak(args.fma_peak_bin)
    print(f"FMA peak (remarl-bench-nn, before): {peak0[2] + f', as a case {peak0[1]:.1f}' if peak0 else 'not available'}")

    foreach = not args.no_foreach_adam
    fac, mad = Facmac(cfg, adam_foreach=foreach), Maddpg(cfg, adam_foreach=foreach)
    fac.full_backward = mad.full_backward = args.full_backward
    print(f"replay: {cfg.capacity} transitions preallocated, {fac.replay.nbytes_per_transition()} "
          f"bytes each; batch {cfg.batch}; Adam foreach={foreach}; actor backward "
          f"{'full' if args.full_backward else 'into the actor only'}")
    cases = {
        "facmac_k1": (lambda: fac.iteration(1), fac.flops(1)),
        "facmac_k2": (lambda: fac.iteration(2), fac.flops(2)),
        "maddpg_k1": (lambda: mad.iteration(1), mad.flops(1)),
        "maddpg_k2": (lambda: mad.iteration(2), mad.flops(2)),
        "act": (fac.act, {"actor forward, 128 rows": fac.act_flops()}),
    }
    # Pieces of the FACMAC iteration, for where the time goes (--cases parts, or by name).
    fb = fac.replay.sample()
    ff = fac.flops(1)
    parts = {
        "p_sample": (fac.replay.sample, {}),
        "p_critic": (lambda: fac.critic_step(fb),
                     {k: v for k, v in ff.items() if k.startswith("critic")}),
        "p_critic_fwd": (lambda: fac.critic_loss(fb), {"forward only": ff["critic step, targets"]
                         + sum(f for f in (dense_flops(linear_shapes(fac.critic), 200),
                                           mixer_flops(fac.mixer, 100)))}),
        "p_actor": (lambda: fac.actor_step(fb, None), {"actor level 1": ff["actor level 1"]}),
        "p_adam_c": (fac.critic_opt.step, {}),
        "p_adam_a": (fac.actor_opt.step, {}),
        "p_clip_c": (lambda: nn.utils.clip_grad_norm_(fac.critic_params, cfg.clip), {}),
        "p_polyak": (fac.polyak, {}),
        "p_snapshot": (lambda: (fac._save_actor(), fac._restore_actor()), {}),
    }
    cases.update(parts)
    if args.cases == "parts":
        args.cases = ",".join(["facmac_k1", *parts])
    chosen = [c.strip() for c in args.cases.split(",") if c.strip()]
    for c in chosen:
        if c not in cases:
            raise SystemExit(f"unknown case {c}; known: {', '.join(cases)}")

    if args.profile:
        from torch.profiler import ProfilerActivity, profile

        fn = cases[args.profile][0]
        for _ in range(args.warmup):
            fn()
        with profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
            for _ in range(20):
                fn()
        print(prof.key_averages(group_by_input_shape=True).table(
            sort_by="self_cpu_time_total", row_limit=30))
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))
        return

    iters = {}
    for c in chosen:
        fn = cases[c][0]
        for _ in range(args.warmup):
            fn()
        if args.iters > 0:
            iters[c] = args.iters
        else:
            t0 = time.perf_counter()
            n = 0
            while time.perf_counter() - t0 < 0.2:
                fn()
                n += 1
            iters[c] = max(1, int(n / (time.perf_counter() - t0) * args.repeat_seconds))

    wall = {c: [] for c in chosen}
    cpu = {c: [] for c in chosen}
    for _ in range(args.repeats):  # round-robin over the cases
        for c in chosen:
            fn, n = cases[c][0], iters[c]
            c0, t0 = time.thread_time(), time.perf_counter()
            for _ in range(n):
                fn()
            t1, c1 = time.perf_counter(), time.thread_time()
            wall[c].append((t1 - t0) / n * 1e3)
            cpu[c].append((c1 - c0) / n * 1e3)
    load_end = loadavg()
    peak1 = fma_peak(args.fma_peak_bin)
    peaks = [p for p in (peak0, peak1) if p]
    # The best of the start-up figures (wall clock) and the case figures (per CPU second): on a
    # shared machine the start-up window can lose the core, the case's CPU-time rate does not.
    peak = max(x for p in peaks for x in p[:2] if x) if peaks else None

    print(f"\nload average at end {load_end}; FMA peak (after): "
          f"{peak1[2] + f', as a case {peak1[1]:.1f}' if peak1 else 'not available'}")
    if peak:
        print(f"peak used for the fractions: {peak:.1f} GFLOP/s (best of the figures above)")
    hdr = (f"{'case':<10} {'iters':>6} {'wall ms median':>14} {'min-max':>15} {'CPU ms':>7} "
           f"{'MFLOP/iter':>10} {'GFLOP/s':>7} {'(CPU)':>6}"
           + (f" {'of peak':>7} {'(CPU)':>6}" if peak else ""))
    print(hdr)
    print("-" * len(hdr))
    results = {}
    for c in chosen:
        med, cmed = statistics.median(wall[c]), statistics.median(cpu[c])
        flops = sum(cases[c][1].values())
        gf, gfc = flops / (med * 1e-3) / 1e9, flops / (cmed * 1e-3) / 1e9
        line = (f"{c:<10} {iters[c]:>6} {med:>14.3f} {min(wall[c]):>7.3f}-{max(wall[c]):<7.3f} "
                f"{cmed:>7.3f} {flops / 1e6:>10.2f} {gf:>7.1f} {gfc:>6.1f}")
        if peak:
            line += f" {gf / peak:>7.3f} {gfc / peak:>6.3f}"
        print(line)
        results[c] = dict(iters=iters[c], ms_median=med, ms_min=min(wall[c]), ms_max=max(wall[c]),
                          ms_all=wall[c], cpu_ms_median=cmed, cpu_ms_all=cpu[c],
                          flops=flops, flops_parts=cases[c][1], gflops=gf, gflops_cpu=gfc,
                          peak_fraction=gf / peak if peak else None)
    print("\nFLOPs per iteration (dense layers only, rule in the docstring):")
    for c in chosen:
        parts = ", ".join(f"{k} {v / 1e6:.2f}" for k, v in cases[c][1].items())
        print(f"  {c}: {sum(cases[c][1].values()) / 1e6:.2f} MFLOP = {parts}")
    for a, b in (("facmac_k2", "facmac_k1"), ("maddpg_k2", "maddpg_k1")):
        if a in results and b in results:
            print(f"  {a}/{b}: time {results[a]['ms_median'] / results[b]['ms_median']:.3f}, "
                  f"FLOPs {results[a]['flops'] / results[b]['flops']:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps(dict(
            torch=torch.__version__, blas=blas_info(), cpu=cpu_model(), load_start=load_start,
            load_end=load_end, fma_peak=[list(p) for p in peaks], peak_used=peak,
            full_backward=args.full_backward, results=results), indent=1))


if __name__ == "__main__":
    main()
