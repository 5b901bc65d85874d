"""The paper's system on top of the generic orchestrator: the block sources (`antiresonance.blocks`,
from the repository's blocks/), the scenario files (`antiresonance.scenarios`, from scenarios/) and
the paper's analyses and reproduction (`antiresonance.paper`)."""
