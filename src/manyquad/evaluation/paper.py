"""What the paper reports, for our reports to show beside our own figures."""

PAPER_FORWARD_VELOCITY: dict[str, float] = {
    "little_dog": 0.8,
    "spot_micro": 1.2,
    "anymal_b": 1.4,
    "anymal_c": 1.4,
    "spot": 1.55,
    "b1": 1.55,
}
"""Mean forward velocity [m/s] of the paper's 16-robot policy (v_max = 1.5 m/s), where its text states one
(Section V-A). For the other ten robots it gives no number: its Figure 3 shows them up to about 1.5 m/s."""

PAPER_FIGURE3_VELOCITY = 1.5
"""[m/s] what the paper's Figure 3 shows for the robots whose velocity its text does not state (about 1.5)."""
