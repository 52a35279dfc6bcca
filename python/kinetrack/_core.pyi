# Type stubs of the Rust binding (crates/kinetrack-py). One section per binding file.
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class CoreError(ValueError): ...

# --- quat.rs ---
def quat_to_scalar_last(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_from_scalar_last(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_enu_to_ned(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_ned_to_enu(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_rotate(quat: npt.ArrayLike, vec: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_from_gravity(acc: npt.ArrayLike) -> npt.NDArray[np.float64]: ...

# --- wire.rs ---

# --- orient.rs ---

# --- orient_filters.rs ---

# --- calib.rs ---
