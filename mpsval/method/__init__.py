"""The method: options and presets, the semi-implicit step and its time loop, the PPE solve
(scipy, pyamg), the neighbour cache and the gauges."""
