# YAML form: a list of sentences, each a list of steps (strings or mappings).
- [point mug, grab]
- [{step: swipe, direction: right}]
- [{step: pinch, width: 0.04, hold: 1.0}, roll 45]
