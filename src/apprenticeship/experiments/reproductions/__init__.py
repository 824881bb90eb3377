"""The paper's experiments: the gridworld (Fig. 3, Fig. 4) and the highway (Table 1)."""
