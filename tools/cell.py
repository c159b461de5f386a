"""A real rig's work cell (the bin and the table in the arm's base frame) read from a YAML file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from tools.errors import ToolError, validation_summary

EXAMPLE = Path(__file__).parent / "config" / "cell_example.yaml"


class _Placed(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    xyz_m: tuple[float, float, float]
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def T_base(self) -> np.ndarray:
        from scipy.spatial.transform import Rotation

        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("xyz", self.rpy_deg, degrees=True).as_matrix()
        T[:3, 3] = self.xyz_m
        return T


class BoxConfig(_Placed):
    """The bin: pose of its inner floor's centre, inner size (x, y, wall height), wall thickness."""

    inner_size_m: tuple[float, float, float] = Field(description="inner x, y and wall height")
    wall_m: float = Field(gt=0.0, le=0.1)

    def model_post_init(self, _context) -> None:
        if min(self.inner_size_m) <= 0:
            raise ValueError(f"inner_size_m must be positive, got {self.inner_size_m}")


class TableConfig(_Placed):
    """The table top: pose of its centre and its size (x, y)."""

    size_m: tuple[float, float]

    def model_post_init(self, _context) -> None:
        if min(self.size_m) <= 0:
            raise ValueError(f"size_m must be positive, got {self.size_m}")


class CellConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    box: BoxConfig
    table: TableConfig


def load_cell(path: Path):
    """The :class:`planning.active.Workcell` a cell file describes (format: ``tools/config/cell_example.yaml``).

    Raises:
        ToolError: the file is not YAML or does not follow the format (the message names the field).
    """
    import yaml

    from planning.active import Workcell

    path = Path(path)
    try:
        cfg = CellConfig.model_validate(yaml.safe_load(path.read_text()))
    except yaml.YAMLError as e:
        raise ToolError(f"cell file {path}: not YAML ({e})") from e
    except ValidationError as e:
        raise ToolError(f"cell file {path} does not follow {EXAMPLE.name}: {validation_summary(e)}") from e
    return Workcell(cfg.box.T_base(), cfg.box.inner_size_m, cfg.box.wall_m, cfg.table.T_base(), cfg.table.size_m)
