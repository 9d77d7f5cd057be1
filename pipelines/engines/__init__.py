"""What runs nodes: the service catalogue (catalog), compose files (compose), the process runner
with restart policies (runner), and the in-process engines used by tests, benchmarks and replay
(lockstep: one router stepping every node on one clock; closed_loop: the lock-step world with a
simulated operator in the loop)."""
