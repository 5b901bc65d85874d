"""The paper's analyses (sections 3-4) on the plain models, its figures, claims and report."""
