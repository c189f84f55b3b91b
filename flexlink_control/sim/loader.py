"""One builder for a closed loop: parameters files in, design, controller, reference and plant out.

The command line, the nodes' tests, the scripts and the benchmarks all start a run the same way::

    s = Setup.from_files("config/fo_smc.yaml", "config/plant_sim.yaml", scenario="tracking")
    tr = s.run(6.0)

Either file may be omitted (the installed ``config/`` is used), and either may be a node's full
parameters file (node-only parameters such as ``safety.*`` are set aside).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

from flexlink_control.core.assembly import Design, build_design, build_reference
from flexlink_control.core.assembly.adaptive import AdaptiveMove, build_law
from flexlink_control.core.errors import FlexlinkError
from flexlink_control.core.laws.controller import FOSMC
from flexlink_control.core.laws.protocols import ReferenceSignal
from flexlink_control.core.parameters.config import ControllerConfig, PlantConfig
from flexlink_control.core.parameters.schema import (
    FO_SMC_NODE_PARAMS,
    FO_SMC_PARAMS,
    PLANT_NODE_PARAMS,
    PLANT_PARAMS,
)
from flexlink_control.core.params import load_params_file, strip_node_params, unknown_parameter
from flexlink_control.core.resources import config_path
from flexlink_control.sim.plant import Plant, whole_periods
from flexlink_control.sim.simulate import (
    Trajectory,
    run_closed_loop,
    run_closed_loop_fast,
    run_closed_loop_timed,
)

__all__ = ["Setup", "controller_params", "plant_params", "build_plant"]


def controller_params(path: str | Path | None = None) -> dict:
    """The design parameters of a fo_smc parameters file (the shipped one by default).

    Parameters
    ----------
    path : str or Path, optional
        The file; None for the shipped config/fo_smc.yaml.
    """
    params = load_params_file(path or config_path("fo_smc.yaml"), "fo_smc")
    return _known(strip_node_params(params, FO_SMC_NODE_PARAMS), FO_SMC_PARAMS, FO_SMC_NODE_PARAMS)


def plant_params(path: str | Path | None = None) -> dict:
    """The plant parameters of a plant_sim parameters file (the shipped one by default).

    Parameters
    ----------
    path : str or Path, optional
        The file; None for the shipped config/plant_sim.yaml.
    """
    params = load_params_file(path or config_path("plant_sim.yaml"), "plant_sim")
    return _known(strip_node_params(params, PLANT_NODE_PARAMS), PLANT_PARAMS, PLANT_NODE_PARAMS)


def _known(params: dict, schema, node_schema) -> dict:
    """``params``, every name known to the schema (an unknown one is refused with the closest
    name of the file's node, its node-only names included: "did you mean safety.tip_limits?").
    """
    names = {s.name for s in schema}
    for name in params:
        if name not in names:
            raise unknown_parameter(name, names | {s.name for s in node_schema})
    return params


def build_plant(cfg: PlantConfig | Mapping) -> Plant:
    """The simulated plant of a plant config (or plant_sim parameters).

    Parameters
    ----------
    cfg : PlantConfig or mapping
        The plant's configuration, or plant_sim's parameters.
    """
    return Plant.from_config(PlantConfig.coerce(cfg))


@dataclass
class Setup:
    """A verified design with its controller and reference, and the plant it runs against."""

    config: ControllerConfig
    plant_config: PlantConfig
    design: Design
    controller: FOSMC
    reference: ReferenceSignal
    plant: Plant

    @classmethod
    def from_params(
        cls,
        controller: Mapping | ControllerConfig,
        plant: Mapping | PlantConfig,
        *,
        scenario: str | None = None,
        check_truth: bool | None = None,
    ) -> "Setup":
        """From flat parameters (or configs); ``scenario`` overrides ``reference.mode``.

        Parameters
        ----------
        controller : mapping or ControllerConfig
            fo_smc's design parameters.
        plant : mapping or PlantConfig
            plant_sim's parameters.
        scenario : str, optional
            A reference.mode in place of the parameters' (flat parameters only).
        check_truth : bool, optional
            Verify the design on the truth model too (default: as the parameters say).
        """
        if scenario is not None:
            if isinstance(controller, ControllerConfig):
                raise FlexlinkError("scenario= needs flat parameters, not a ControllerConfig")
            controller = dict(controller, **{"reference.mode": scenario})
        cfg = ControllerConfig.coerce(controller)
        pcfg = PlantConfig.coerce(plant)
        if abs(pcfg.dt - cfg.dt) > 1e-12:
            raise FlexlinkError(
                f"the plant runs at {pcfg.rate_hz:g} Hz but the controller was designed for "
                f"{cfg.rate_hz:g} Hz"
            )
        design = build_design(cfg, check_truth=check_truth)
        law = build_law(design, cfg)
        return cls(
            config=cfg,
            plant_config=pcfg,
            design=design,
            controller=law,
            # a re-planned move's reference is the move under way (it switches with the law)
            reference=getattr(law, "reference", None) or build_reference(cfg, design),
            plant=build_plant(pcfg),
        )

    @classmethod
    def from_files(
        cls,
        controller_file: str | Path | None = None,
        plant_file: str | Path | None = None,
        *,
        scenario: str | None = None,
        controller_overrides: Mapping | None = None,
        plant_overrides: Mapping | None = None,
        check_truth: bool | None = None,
    ) -> "Setup":
        """From parameters files (the shipped ones where None), with optional overrides.

        Parameters
        ----------
        controller_file, plant_file : str or Path, optional
            The parameters files; None for the shipped ones.
        scenario : str, optional
            A reference.mode in place of the file's.
        controller_overrides, plant_overrides : mapping, optional
            Parameters over the files'.
        check_truth : bool, optional
            Verify the design on the truth model too (default: as the parameters say).
        """
        c = controller_params(controller_file)
        c.update(controller_overrides or {})
        p = plant_params(plant_file)
        p.update(plant_overrides or {})
        return cls.from_params(c, p, scenario=scenario, check_truth=check_truth)

    def run_node_loop(
        self, duration: float, plant: Plant | None = None, plant_config: PlantConfig | None = None
    ) -> Trajectory:
        """fo_smc's loop against a driver (``simulate.run_closed_loop_timed``: the plant's delay
        in whole periods, its timing faults, the observer fed the reported effort), on this
        setup's plant or on ``plant`` built from ``plant_config``. An auto
        ``control.delay_periods`` takes the plant's delay.

        Parameters
        ----------
        duration : float
            Simulated seconds.
        plant : Plant, optional
            A plant in place of this setup's (give its plant_config too).
        plant_config : PlantConfig, optional
            The configuration plant was built from.
        """
        if plant is None:
            plant, plant_config = self.plant, self.plant_config
        delay = whole_periods(plant_config.delay)
        if self.config.control.delay_periods < 0:  # auto: the contract of this driver
            self.controller.set_delay_periods(delay)
        return run_closed_loop_timed(
            self.controller, plant, self.reference, duration, plant_config.faults, delay=delay
        )

    def run(
        self,
        duration: float,
        *,
        fast: bool = False,
        progress: Callable[[float], None] | None = None,
        node_loop: bool = False,
    ) -> Trajectory:
        """Simulate ``duration`` seconds from the plant's initial state (the loop is reset).

        With timing faults in the plant config, with ``node_loop``, or for a re-planned move
        (``reference.replan``), the loop is fo_smc's against a driver
        (:func:`~flexlink_control.sim.simulate.run_closed_loop_timed`: the plant's delay in whole
        periods, the observer fed the reported effort).

        Parameters
        ----------
        duration : float
            Simulated seconds.
        fast : bool
            The fused loop (same result to rounding, several times faster).
        progress : callable, optional
            Called with the simulated time every 1000 samples (the object loop).
        node_loop : bool
            fo_smc's loop against a driver (:meth:`run_node_loop`).
        """
        self.plant.reset()
        # a re-planned move fits the torques the driver reports, as it does in fo_smc
        if (
            self.plant_config.faults.active
            or node_loop
            or isinstance(self.controller, AdaptiveMove)
        ):
            return self.run_node_loop(duration)
        if fast:
            return run_closed_loop_fast(self.controller, self.plant, self.reference, duration)
        return run_closed_loop(
            self.controller, self.plant, self.reference, duration, progress=progress
        )
