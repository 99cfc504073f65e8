"""The scenario harness: a whole run (simulator, edge logic, brain) in one process on simulated time.

It sits above the simulator, the edge and the brain, and imports all three; none of them imports it."""
