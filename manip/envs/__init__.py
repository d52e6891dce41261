"""Gymnasium environments of the project's plants, with payload switches in mid-episode:
``manip/PayloadArm-v0`` and ``manip/PayloadCart-v0`` (registered on ``import manip`` by
`registration`; gymnasium imports the classes only when one is made). Their settings and CARL-style
context features (`settings`), the N episodes in one plant that a single environment (N = 1) and
the native vector environment share, stepped by one compiled call (`episodes`), their frames for
``render_mode="rgb_array"`` (`rendering`), the single environment (`payload_env`) and the vector
environment over N copies in one MjModel (`vector`).
May import manip.show (the lit scene and its palette, to render), manip.scheme2 (the ladder's
objects), manip.runs, manip.physics, manip.errors; nothing above it (manip.study, manip.cli).
manip.show imports nothing of it."""
