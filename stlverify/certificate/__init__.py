"""Certified (sound in floating point) bounds of the law: interval enclosures through the compiled
kernel, the paper's threshold certificate ``delta_i`` with its Zeno bound, the first-order path
certificate, and their independent recheck.
"""

from __future__ import annotations

from .enclosure import (BoxFailure, LawEnclosure, NoBox, compiled_law, enclose_law, enclose_refined, kernel_module,
                        point_magnitudes, speed_bound, velocity_bound)
from .path import REMAINDER_SHARE, certify_agents, certify_path, verify_path
from .pieces import BOUND_MARGIN, RULE, PathCertificate, Piece, parse_path_certificate
from .recheck import CertificateCheck, PathCheck, check_certificate, check_path_certificate
from .records import CERT_SCHEMA, Provenance, Verdict, provenance_reasons, read_matrix, read_number, read_vector, weaker
from .threshold import (BoxSearch, Certificate, THRESHOLD_MARGIN, certify, from_compiled, parse_certificate, verify,
                        zeno_bound)
from ..core.surface import check_exports

__all__ = [
    "BOUND_MARGIN", "BoxFailure", "BoxSearch", "CERT_SCHEMA", "Certificate", "CertificateCheck", "LawEnclosure", "NoBox",
    "PathCertificate", "PathCheck", "Piece", "Provenance", "REMAINDER_SHARE", "RULE", "THRESHOLD_MARGIN", "Verdict", "certify", "certify_agents",
    "certify_path", "check_certificate", "check_path_certificate", "compiled_law", "enclose_law", "enclose_refined", "from_compiled",
    "kernel_module", "parse_certificate", "parse_path_certificate", "point_magnitudes", "provenance_reasons",
    "read_matrix", "read_number", "read_vector", "speed_bound", "velocity_bound", "verify", "verify_path", "weaker",
    "zeno_bound",
]

check_exports(__name__, __all__, ('enclosure', 'path', 'pieces', 'recheck', 'records', 'threshold'))
