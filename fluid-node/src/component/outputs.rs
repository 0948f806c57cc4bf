//! The fluid's outputs: the value of each output variable, read from the solver of either
//! dimension (the sensor heads by each sensor's position).

use super::params::Sensor;
use crate::solver::FluidSolver;
use schemas::{Field, Location, ModelError, Value};

/// The bottom head a sensor reads, in the solver's dimension.
pub(super) trait SensorHead {
    fn sensor_head(&self, sensor: &Sensor) -> f64;
}

impl SensorHead for FluidSolver<2> {
    fn sensor_head(&self, sensor: &Sensor) -> f64 {
        self.bottom_head(sensor.x)
    }
}

impl SensorHead for FluidSolver<3> {
    fn sensor_head(&self, sensor: &Sensor) -> f64 {
        // `config3` refused a sensor without y; the centreline is never used.
        let g = self.grid();
        let y = sensor.y.unwrap_or(0.5 * (g.origin[1] + g.upper[1]));
        self.bottom_head(sensor.x, y)
    }
}

/// The value of output `name` (checked against the describe reply by the wrapper).
pub(super) fn output<const D: usize>(
    s: &FluidSolver<D>,
    sensors: &[Sensor],
    name: &str,
) -> Result<Value, ModelError>
where
    FluidSolver<D>: SensorHead,
{
    let cells = |data: Vec<f64>, components: usize| {
        Value::Field(Field::vector(
            Location::GridCells,
            0,
            components as u32,
            data,
        ))
    };
    let faces = |location: Location, axis: usize| {
        Value::Field(Field::scalar(location, 0, s.u[axis].clone()))
    };
    let v = match name {
        "porosity" => cells(s.porosity.clone(), 1),
        "pressure" => cells(s.pressure.clone(), 1),
        "darcy_force" => cells(s.darcy_force(), D),
        "velocity" => cells(s.cell_velocity(), D),
        "wet_fraction" => cells(s.fraction.clone(), 1),
        "sensor_heads" => Value::Field(Field::scalar(
            Location::Sensors,
            0,
            sensors.iter().map(|x| s.sensor_head(x)).collect(),
        )),
        "velocity_faces_x" => faces(Location::GridFacesX, 0),
        "velocity_faces_y" if D == 3 => faces(Location::GridFacesY, 1),
        "velocity_faces_y" => {
            return Err(ModelError::UnknownVariable(
                "`velocity_faces_y` exists on a 3D grid only; this fluid's grid is 2D (x, z)"
                    .into(),
            ))
        }
        "velocity_faces_z" => faces(Location::GridFacesZ, D - 1),
        "inflow_volume" => Value::f64(s.balance.inflow),
        "outflow_volume" => Value::f64(s.balance.outflow),
        "stored_volume" => Value::f64(s.stored_volume()),
        "porosity_exchange_volume" => Value::f64(s.balance.porosity_exchange),
        "clipping_volume" => Value::f64(s.balance.clipping),
        "water_balance_error" => Value::f64(s.balance_error()),
        "max_pore_speed" => Value::f64(s.max_pore_speed()),
        other => return Err(ModelError::UnknownVariable(format!("`{other}`"))),
    };
    Ok(v)
}
