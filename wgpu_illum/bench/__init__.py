"""The benchmark: speed against error, the peers (pygfx, Mesa GL), cold start and f16 probes. A tool on top of the renderer."""
