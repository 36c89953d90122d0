"""cobra: planning toolkit for the COBRA snake robot (Salagame et al., arXiv 2503.06402).

Pipeline, data flowing one way: map -> path -> corridor -> gait plan -> simulation -> export.
"""

__version__ = "0.1.0"
