"""What the unequal-pair and friction kernels carry from step to step: spin and
torque, moments of inertia, the damping rule's coefficients, and each contact's
tangential history; its checkpoint state. SI units."""

from __future__ import annotations

import math

import numpy as np


class ContactHistory:
    """The state the unequal-pair and friction kernels carry: spin and torque,
    moments of inertia, the damping rule's coefficients and the contact history."""

    def __init__(self, scene):
        n = scene.n
        m_ref = float(scene.mass.min()) / 2
        self.mu = float(scene.friction)
        self.gcoef = float(scene.damping) / math.sqrt(m_ref)  # γ_ij = gcoef √m*_ij (kg/s)
        self.gwall = np.ascontiguousarray(scene.wall_damping(), dtype=float)
        self.inertia = np.ascontiguousarray(scene.moment_of_inertia, dtype=float)
        self.spin = np.zeros(n)
        self.torque = np.zeros(n)
        # Slots per particle: the most discs of the smallest radius that touch one of the largest.
        r_min, r_max = float(scene.radius.min()), float(scene.radius.max())
        slots = int(math.pi / math.asin(r_min / (r_max + r_min))) + 2 if self.mu > 0 else 0
        self.slot_j = np.full((n, slots), -1, dtype=np.int64)
        self.slot_d = np.zeros((n, slots))
        self.new_j = np.full((n, slots), -1, dtype=np.int64)
        self.new_d = np.zeros((n, slots))
        self.wall_d = np.zeros((n if self.mu > 0 else 0, 4))
        self.overflow = np.zeros(1, dtype=np.int64)

    #: What :meth:`state` keeps: the spin ω (rad/s); the torque (N·m), whose last value
    #: velocity Verlet's first half kick of ω uses; each contact's slip δ (m) and the
    #: particle it is against (−1: an empty slot); the walls' δ; and the count of
    #: contacts whose history found no slot (``info``'s ``history_overflows``).
    STATE = ("spin", "torque", "history_partner", "history_slip", "wall_slip", "history_overflows")

    def _arrays(self) -> tuple[np.ndarray, ...]:
        return self.spin, self.torque, self.slot_j, self.slot_d, self.wall_d, self.overflow

    def state(self, place: np.ndarray, number: np.ndarray) -> dict:
        """:data:`STATE`, copies in the particles' own order: row ``place[q]`` holds
        particle q, and row r particle ``number[r]`` (the engine's cell-list arrays)."""
        out = {}
        for name, now in zip(self.STATE, self._arrays()):
            out[name] = now[place] if now.ndim and len(now) == len(place) else now.copy()
        partner = out["history_partner"]  # rows, as the kernel keeps them: particles
        out["history_partner"] = np.where(partner >= 0, number[np.maximum(partner, 0)], -1)
        # An empty slot's δ is left over from the kernel's scratch copy and never read: 0.
        out["history_slip"] = np.where(partner >= 0, out["history_slip"], 0.0)
        return out

    def checked(self, state: dict) -> dict:
        """``state``'s :data:`STATE`, as arrays of this engine's shapes and types;
        ValueError when one is missing or of another shape. Without friction nothing
        turns and there is no history: a state without them (an older checkpoint's) is
        complete."""
        out = {}
        for name, now in zip(self.STATE, self._arrays()):
            if name not in state and self.mu == 0:
                out[name] = now.copy()
                continue
            if name not in state:
                raise ValueError(
                    f"checkpoint has no {name} (the spin and contact history of friction and unequal pairs)"
                )
            value = np.asarray(state[name])
            if value.shape != now.shape:
                raise ValueError(f"checkpoint {name} has shape {value.shape}, this engine {now.shape}")
            out[name] = value.astype(now.dtype)
        return out

    def restore(self, state: dict, place: np.ndarray, number: np.ndarray) -> None:
        """Take back :meth:`checked`'s arrays, particle q's into row ``place[q]``."""
        partner = state["history_partner"]
        state = {**state, "history_partner": np.where(partner >= 0, place[np.maximum(partner, 0)], -1)}
        for name, now in zip(self.STATE, self._arrays()):
            value = state[name]
            now[...] = value[number] if now.ndim and len(now) == len(number) else value

    def info(self) -> dict:
        return {
            "damping_rule": "e fixed per pair kind, gamma from each pair's m*",
            "friction": self.mu,
            "rotation": self.mu > 0,
            "history_slots": self.slot_j.shape[1],
            "history_overflows": int(self.overflow[0]),
        }
