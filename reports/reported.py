"""Numbers reported in the seed paper, as data (never as our results).

Source: SchellingFormer (AAAI 2026), Tables 1-3, as restated in
``docs/protocol.md`` section 8. Table 1 is on the Chen et al. 2012 Schelling data
(SHREC 2007 watertight meshes, 340 train / 60 test). "-" in the paper (MSG and SP report F1
only) is ``None`` here.

Each row carries ``suite_method``: the name of the suite's implementation that reproduces it,
or ``None`` when there is no public code (CA-SAMNet, MMA-POINet: reported only). DS-Net (Chen et al.
2022) has none either; its row is reproduced by the suite's DS-Net-style stand-in, ``meshcnn-sphm``
(MeshCNN under the region-aware loss, as the paper describes DS-Net), not by DS-Net's own code.
"""
from __future__ import annotations

from dataclasses import dataclass

METRICS = ("f1", "tpr", "fdr", "mde")
REPORTED_DATASET = "schelling2012"  # the data the paper's numbers come from
SOURCE = "SchellingFormer (AAAI 2026), Tables 1-3 (restated in docs/protocol.md section 8)"


@dataclass(frozen=True)
class ReportedRow:
    label: str  # the paper's row name
    suite_method: str | None  # the suite's method name, None: no implementation
    f1: float | None
    tpr: float | None = None
    fdr: float | None = None
    mde: float | None = None

    def value(self, metric: str) -> float | None:
        return getattr(self, metric)

    @property
    def implemented(self) -> bool:
        return self.suite_method is not None


# Table 1, in the paper's row order.
TABLE1: tuple[ReportedRow, ...] = (
    ReportedRow("MSG", "msg", 0.1934),
    ReportedRow("SP", "sp", 0.3232),
    ReportedRow("PointNet++", "pointnet2", 0.4103, 0.3920, 0.5089, 0.0216),
    ReportedRow("PointNet++*", "pointnet2-sphm", 0.4498, 0.4129, 0.4217, 0.0205),
    ReportedRow("DynGraphCNN", "dgcnn", 0.4347, 0.3875, 0.4280, 0.0209),
    ReportedRow("DynGraphCNN*", "dgcnn-sphm", 0.4699, 0.4049, 0.3929, 0.0204),
    ReportedRow("DS-Net", "meshcnn-sphm", 0.4872, 0.4176, 0.3709, 0.0201),
    ReportedRow("CA-SAMNet", None, 0.5221, 0.4366, 0.3514, 0.0211),
    ReportedRow("MMA-POINet", None, 0.5258, 0.4487, 0.3633, 0.0203),
    ReportedRow("SchellingFormer", "schellingformer", 0.6507, 0.6019, 0.2483, 0.0160),
)

# Table 2 (SchellingFormer ablation): (features, laplacian) -> reported row. The features key
# and the laplacian flag match `methods.ablations.ABLATION_GRID`.
TABLE2: tuple[tuple[str, bool, ReportedRow], ...] = (
    ("xyz", False, ReportedRow("Coordinates", None, 0.54705, 0.5004, 0.35641, 0.01809)),
    ("xyz+gauss", False, ReportedRow("+Gaussian", None, 0.63927, 0.58878, 0.25572, 0.01584)),
    ("xyz+gauss+gaussdiff", False, ReportedRow("+GaussDiff", None, 0.64224, 0.5874, 0.24803, 0.01689)),
    ("xyz+gauss+gaussdiff", True, ReportedRow("+Laplacian", "schellingformer", 0.65068, 0.60187, 0.24827, 0.01598)),
)

# Table 3: CNN backbone vs Transformer. The paper's text compares SchellingFormer with DS-Net,
# which it describes as built on MeshCNN; its CNN row equals MMA-POINet's Table 1 row although the
# text quotes DS-Net's (0.4872 / 0.4176 / 0.3709 / 0.0201): see TABLE3_NOTE. The suite's CNN row is
# its DS-Net-style MeshCNN under the region loss; the point CNN (DGCNN) on the same loss is a second
# row, which the paper does not have (no reported numbers).
TABLE3: tuple[ReportedRow, ...] = (
    ReportedRow("w/ CNN", "meshcnn-sphm", 0.5258, 0.4487, 0.3633, 0.0203),
    ReportedRow("w/ point CNN", "dgcnn-sphm", None),
    ReportedRow("w/ Transformer", "schellingformer", 0.6507, 0.6019, 0.2483, 0.0160),
)
TABLE3_NOTE = ("The paper's text calls the CNN row DS-Net and quotes DS-Net's 0.4872 / 0.4176 / 0.3709 / "
               "0.0201, but its Table 3 CNN row equals MMA-POINet's Table 1 row (0.5258 / 0.4487 / 0.3633 / "
               "0.0203): the paper is inconsistent (docs/protocol.md section 8). The reported column shows the "
               "table's numbers.")

SUITE_TO_TABLE1 = {row.suite_method: row for row in TABLE1 if row.suite_method}


def table1_row_for(method: str) -> ReportedRow | None:
    """The reported Table 1 row reproduced by a suite method, or None."""
    return SUITE_TO_TABLE1.get(method)
