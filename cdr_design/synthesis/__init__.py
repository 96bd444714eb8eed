"""Design steps, one module each: graph algebra, the paper's assumptions, the observer
LMI (4), Lemma 3, the feedback gain K and the coupling policy."""
