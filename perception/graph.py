"""Cylinder graphs: an object as primitives (nodes) joined by the paper's rule.

Nodes are inserted one after the other (largest primitive first); each new node is joined to
the node already in the graph whose centre is closest to its own, the edge carrying that
centre distance. The result is a tree that keeps the object's topology (section II-C).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["CylinderGraph", "Node", "build_graph"]


@dataclass(frozen=True)
class Node:
    """A primitive: its cylinder id, radius, length, centre (3,) and unit axis (3,), metres."""

    cylinder_id: int
    radius_m: float
    length_m: float
    center: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class CylinderGraph:
    """Nodes and undirected edges ``(i, j, distance_m)`` between node indices (i < j)."""

    nodes: tuple[Node, ...]
    edges: tuple[tuple[int, int, float], ...]

    def __len__(self) -> int:
        return len(self.nodes)

    def neighbours(self, i: int) -> list[tuple[int, float]]:
        """(node index, edge distance) of the nodes joined to node ``i``."""
        out = [(j, d) for a, j, d in self.edges if a == i]
        return out + [(a, d) for a, j, d in self.edges if j == i]

    def transformed(self, T_new_old: np.ndarray) -> CylinderGraph:
        """The same graph with centres and axes in another frame."""
        R, t = T_new_old[:3, :3], T_new_old[:3, 3]
        nodes = tuple(Node(n.cylinder_id, n.radius_m, n.length_m, R @ n.center + t, R @ n.axis) for n in self.nodes)
        return CylinderGraph(nodes, self.edges)

    def to_dict(self) -> dict:
        return {
            "nodes": [
                {
                    "cylinder_id": n.cylinder_id,
                    "radius_m": n.radius_m,
                    "length_m": n.length_m,
                    "center": np.asarray(n.center).tolist(),
                    "axis": np.asarray(n.axis).tolist(),
                }
                for n in self.nodes
            ],
            "edges": [[i, j, d] for i, j, d in self.edges],
        }

    @classmethod
    def from_dict(cls, d: dict) -> CylinderGraph:
        nodes = tuple(
            Node(
                int(n["cylinder_id"]),
                float(n["radius_m"]),
                float(n["length_m"]),
                np.asarray(n["center"], float),
                np.asarray(n["axis"], float),
            )
            for n in d["nodes"]
        )
        return cls(nodes, tuple((int(i), int(j), float(dist)) for i, j, dist in d["edges"]))


def build_graph(nodes: Sequence[Node]) -> CylinderGraph:
    """The graph of primitives in insertion order, each joined to the closest node before it.

    Args:
        nodes: primitives in the order they are inserted (the caller decides, e.g. by size).
    """
    nodes = tuple(nodes)
    edges = []
    if nodes:
        centers = np.array([n.center for n in nodes], float)
        for k in range(1, len(nodes)):  # a handful of primitives per object
            d = np.linalg.norm(centers[:k] - centers[k], axis=1)
            j = int(np.argmin(d))
            edges.append((j, k, float(d[j])))
    return CylinderGraph(nodes, tuple(edges))
