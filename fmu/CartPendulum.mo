within;
model CartPendulum
  "Cart with a pendulum hanging below it (gantry crane load), eq. (1) of Chen et al., Actuators 2025, 14, 245"
  // Model of record for the CartPendulum FMU (spec: shared/spec/plant.md).
  // theta = 0 is the pendulum hanging straight down, so the open-loop plant is
  // stable and lightly damped.
  //
  // The exported FMU carries one parameter that is not part of the physics and is
  // therefore not declared here: rk_tolerance, the relative and absolute error
  // tolerance of the embedded Dormand-Prince 5(4) integrator that Co-Simulation
  // doStep uses between communication points (fmu/variables.toml, in_mo = false).
  // A Modelica tool chooses its own integrator and tolerance.
  // min (masses and lengths > 0 as the smallest normal double) and displayUnit agree
  // with fmu/variables.toml (tests/test_fmu_metadata.py).
  // The initial state is the states' start values (fixed = true), the one way to set
  // it: modify them, e.g. CartPendulum plant(theta(start = 0.3)); the FMU declares the
  // states as outputs with initial = "exact" and the same start values.

  parameter Real Mc(unit = "kg", min = 2.2250738585072014e-308) = 18.04 "Cart mass";
  parameter Real Mp(unit = "kg", min = 2.2250738585072014e-308) = 4.06 "Pendulum mass";
  parameter Real lg(unit = "m", min = 2.2250738585072014e-308) = 0.2 "Distance from the pivot to the pendulum's centre of gravity";
  parameter Real Ir(unit = "kg.m2", min = 2.2250738585072014e-308) = 0.14 "Pendulum moment of inertia about its centre of gravity";
  parameter Real eta_c(unit = "N.s/m", min = 0) = 44.84 "Viscous damping of the cart";
  parameter Real eta_p(unit = "N.m.s/rad", min = 0) = 0.0015 "Viscous damping of the pendulum pivot";
  parameter Real g(unit = "m/s2", min = 0) = 9.81 "Gravitational acceleration";
  parameter Boolean linearized = false
    "Use the linear model (2) about theta = 0 instead of the nonlinear model (1)";

  input Real u(unit = "N") "Force the actuator delivers to the cart (including any actuator bias)";
  input Real F_dist(unit = "N") "Disturbance force on the cart";
  input Real tau_dist(unit = "N.m") "Disturbance torque on the pendulum";

  output Real d(unit = "m", start = 0, fixed = true) "Cart position";
  output Real theta(unit = "rad", displayUnit = "deg", start = 0, fixed = true) "Pendulum angle (0 = hanging down)";
  output Real d_dot(unit = "m/s", start = 0, fixed = true) "Cart velocity";
  output Real theta_dot(unit = "rad/s", displayUnit = "deg/s", start = 0, fixed = true) "Pendulum angular velocity";

protected
  Real cos_theta "cos(theta), or 1 in the linear model";
  Real sin_theta "sin(theta), or theta in the linear model";
  Real centrifugal(unit = "N") "Mp*lg*theta_dot^2*sin(theta) on the cart, or 0 in the linear model";

equation
  cos_theta = if linearized then 1 else cos(theta);
  sin_theta = if linearized then theta else sin(theta);
  centrifugal = if linearized then 0 else Mp * lg * theta_dot ^ 2 * sin(theta);
  der(d) = d_dot;
  der(theta) = theta_dot;
  (Mc + Mp) * der(d_dot) + Mp * lg * cos_theta * der(theta_dot) + eta_c * d_dot - centrifugal = u + F_dist;
  Mp * lg * cos_theta * der(d_dot) + (Ir + Mp * lg ^ 2) * der(theta_dot) + eta_p * theta_dot + Mp * g * lg * sin_theta = tau_dist;
  annotation(experiment(StartTime = 0, StopTime = 5));
end CartPendulum;
