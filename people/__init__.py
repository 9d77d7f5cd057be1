"""Models of people: the hand's anatomy and skeleton (hand_model, skeleton: every hand reader
completes its joints with them) and the simulated people who drive the hand source, the
benchmarks and training (script: the operator's sentences; motion: how a hand moves; operator:
a person making gesture sentences; teleoperator: a person steering the arm with the palm).

No service is imported from here; the hand source and the pipelines import it."""
