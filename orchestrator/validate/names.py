"""How names in sweep files are written."""

import re

IDENTIFIER = re.compile(r"^[A-Za-z_]\w*$")  # a free variable or a constant
DOTTED = re.compile(r"^[A-Za-z_]\w*\.\S+$")  # instance.variable
