"""Interval trajectory datasets: a simulation config (TOML) -> Q batched trajectories over S_p -> one file.

    cfg = SimulationConfig.from_toml(path)   # [vehicle] [fuzzy] [sampling] [maneuver] [simulation]
    ds = simulate_dataset(cfg)               # IntervalDataset: t, states (Q, N+1, 12), params, nominal_index, ...
    ds.save("remus.pt"); load_dataset("remus.pt")   # read with torch.load(weights_only=True)
"""

from neurofuzzy.data.config import (
    DTYPES,
    VEHICLE_PRESETS,
    FuzzyEntry,
    IntegrationConfig,
    ManeuverConfig,
    SamplingConfig,
    SimulationConfig,
    VehicleConfig,
)
from neurofuzzy.data.dataset import DATASET_FORMAT_VERSION, IntervalDataset
from neurofuzzy.data.file_format import FORMAT_TAG, load_dataset, save_dataset
from neurofuzzy.data.simulate import (assemble_dataset, build_fuzzy, build_parameter_set, build_vehicle,
                                      simulate_dataset, simulate_rows)

__all__ = [
    "SimulationConfig", "VehicleConfig", "FuzzyEntry", "SamplingConfig", "ManeuverConfig", "IntegrationConfig", "IntervalDataset",
    "simulate_dataset", "load_dataset", "save_dataset",
]
