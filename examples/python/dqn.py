"""A CleanRL-style double DQN with hindsight instruction relabeling on ``hal/LowLevel-v0``.

One file, read top to bottom: the goal-conditioned Q-network is a NumPy MLP
(hand-written backward pass and Adam; no deep-learning framework needed), its
input the object state and a bag of words of the goal instruction; HIR
(``hir.py``) relabels every episode over ``info["achieved"]`` (V_t) before it
enters the replay buffer. The goals are the 80 meanings of ``clevr_standard``,
each read as its canonical sentence.

    python examples/python/dqn.py                      # about 10 minutes on one core
    python examples/python/dqn.py --total-steps 20000  # a quick look

It prints goals reached per 100-step episode (epsilon 0.05) every
``--eval-every`` steps, beside uniformly random pushes.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import hal
from hir import Step, relabel


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--backend", default="kinematic")
    p.add_argument("--total-steps", type=int, default=100_000)
    p.add_argument("--learning-starts", type=int, default=2_000)
    p.add_argument("--buffer-size", type=int, default=200_000)
    p.add_argument("--batch-size", type=int, default=128)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--gamma", type=float, default=0.9)
    p.add_argument("--tau", type=float, default=0.05, help="Polyak rate of the target network, per update")
    p.add_argument("--train-every", type=int, default=2, help="environment steps per gradient step")
    p.add_argument("--epsilon-end", type=float, default=0.1)
    p.add_argument("--exploration-fraction", type=float, default=0.3)
    p.add_argument("--future-k", type=int, default=4, help="HIR's future relabels per step")
    p.add_argument("--hidden", type=int, default=256)
    p.add_argument("--eval-every", type=int, default=20_000)
    p.add_argument("--eval-episodes", type=int, default=10)
    return p.parse_args()


class MLP:
    """A ReLU MLP with Adam: ``forward`` keeps what ``backward`` needs."""

    def __init__(self, sizes, rng, lr):
        self.params = []
        for i, o in zip(sizes[:-1], sizes[1:]):
            self.params += [rng.normal(0, np.sqrt(2 / i), (i, o)).astype(np.float32), np.zeros(o, np.float32)]
        self.m = [np.zeros_like(p) for p in self.params]
        self.v = [np.zeros_like(p) for p in self.params]
        self.lr, self.t = lr, 0

    def forward(self, x):
        self.acts = [x]
        n = len(self.params) // 2
        for k in range(n):
            x = x @ self.params[2 * k] + self.params[2 * k + 1]
            if k < n - 1:
                x = np.maximum(x, 0)
            self.acts.append(x)
        return x

    def backward(self, grad_out):
        grads = [None] * len(self.params)
        g = grad_out
        for k in reversed(range(len(self.params) // 2)):
            grads[2 * k] = self.acts[k].T @ g
            grads[2 * k + 1] = g.sum(0)
            if k > 0:
                g = (g @ self.params[2 * k].T) * (self.acts[k] > 0)
        self.t += 1
        for i, (p, gr) in enumerate(zip(self.params, grads)):
            self.m[i] = 0.9 * self.m[i] + 0.1 * gr
            self.v[i] = 0.999 * self.v[i] + 0.001 * gr * gr
            mh, vh = self.m[i] / (1 - 0.9**self.t), self.v[i] / (1 - 0.999**self.t)
            p -= self.lr * mh / (np.sqrt(vh) + 1e-8)

    def copy_from(self, other, tau=1.0):
        for p, q in zip(self.params, other.params):
            p *= 1 - tau
            p += tau * q


def main():
    args = parse_args()
    rng = np.random.default_rng(args.seed)
    family = hal.Family("clevr_standard")
    texts = [t for t, _ in family.meanings()]  # one sentence per meaning
    env = gym.make("hal/LowLevel-v0", backend=args.backend, goal_texts=texts)
    eval_env = gym.make("hal/LowLevel-v0", backend=args.backend, goal_texts=texts)
    u = env.unwrapped
    # the goal's input: a bag of words of its sentence, one row per meaning
    vocab = u.vocabulary()
    goal_bow = np.zeros((u.num_meanings, len(vocab) + 2), np.float32)
    for m in range(u.num_meanings):
        for i in u.encode(u.meaning_text(m)):
            if i:
                goal_bow[m, i] += 1
    goal_bow /= goal_bow.sum(1, keepdims=True)
    state_dim = int(np.prod(env.observation_space["observation"].shape))
    n_actions = env.action_space.n

    def inputs(states, goals):
        return np.concatenate([states.reshape(len(states), -1), goal_bow[goals]], 1)

    q = MLP([state_dim + goal_bow.shape[1], args.hidden, args.hidden, n_actions], rng, args.lr)
    q_target = MLP([state_dim + goal_bow.shape[1], args.hidden, args.hidden, n_actions], rng, args.lr)
    q_target.copy_from(q)

    # replay buffer: states, actions, goal meanings, rewards, next states, terminal flags
    N = args.buffer_size
    buf_s = np.zeros((N, state_dim), np.float32)
    buf_s2 = np.zeros((N, state_dim), np.float32)
    buf_a = np.zeros(N, np.int64)
    buf_g = np.zeros(N, np.int64)
    buf_r = np.zeros(N, np.float32)
    buf_d = np.zeros(N, np.float32)
    size = pos = 0

    def store(tuples):
        nonlocal size, pos
        for s, a, g, r, s2, term in tuples:
            buf_s[pos], buf_a[pos], buf_g[pos], buf_r[pos], buf_s2[pos] = s.ravel(), a, g, r, s2.ravel()
            buf_d[pos] = 1.0 if (term or r > 0) else 0.0  # a reached goal ends its instruction
            pos = (pos + 1) % N
            size = min(size + 1, N)

    def act(obs, goal, epsilon):
        if rng.random() < epsilon:
            return int(rng.integers(n_actions))
        return int(np.argmax(q.forward(inputs(obs["observation"][None], np.array([goal])))[0]))

    def evaluate(policy_epsilon, episodes, seed):
        goals = []
        for e in range(episodes):
            obs, info = eval_env.reset(seed=seed + e)
            while True:
                obs, _, term, trunc, info = eval_env.step(act(obs, u.meaning_of(obs["text"]), policy_epsilon))
                if term or trunc:
                    goals.append(info["goals_reached"])
                    break
        return float(np.mean(goals))

    random_goals = evaluate(1.0, args.eval_episodes, 10_000)
    print(f"random pushes: {random_goals:.2f} goals per episode")
    start = time.time()
    obs, info = env.reset(seed=args.seed)
    episode, step, updates = [], 0, 0
    while step < args.total_steps:
        epsilon = max(args.epsilon_end, 1 - step / (args.exploration_fraction * args.total_steps))
        goal = u.meaning_of(obs["text"])
        a = act(obs, goal, epsilon)
        nxt, r, term, trunc, info = env.step(a)
        episode.append(Step(obs["observation"], a, info["goal"], r, nxt["observation"], info["achieved"], term))
        obs = nxt
        step += 1
        if term or trunc:
            store(relabel(episode, rng, k=args.future_k, gamma=args.gamma))  # HIR over V_t
            episode = []
            obs, info = env.reset()
        if step >= args.learning_starts and step % args.train_every == 0:
            idx = rng.integers(0, size, args.batch_size)
            s, s2, g = buf_s[idx], buf_s2[idx], buf_g[idx]
            # double DQN: the online network picks a', the target network values it
            a2 = np.argmax(q.forward(inputs(s2, g)), 1)
            q2 = q_target.forward(inputs(s2, g))[np.arange(len(idx)), a2]
            target = buf_r[idx] + args.gamma * (1 - buf_d[idx]) * q2
            pred = q.forward(inputs(s, g))
            err = pred[np.arange(len(idx)), buf_a[idx]] - target
            grad = np.zeros_like(pred)
            grad[np.arange(len(idx)), buf_a[idx]] = np.clip(err, -1, 1) / len(idx)  # Huber
            q.backward(grad)
            q_target.copy_from(q, args.tau)
            updates += 1
        if step % args.eval_every == 0:
            score = evaluate(0.05, args.eval_episodes, 20_000)
            print(f"step {step:>7}: {score:5.2f} goals per episode (epsilon 0.05), "
                  f"{updates} updates, {time.time() - start:6.0f} s")
    print(f"done: random pushes {random_goals:.2f}, the agent {evaluate(0.05, 50, 30_000):.2f} goals per episode "
          f"(50 episodes, epsilon 0.05) after {args.total_steps} steps, {time.time() - start:.0f} s")


if __name__ == "__main__":
    main()
