<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="MeStatusPlant" instantiationToken="{3b6e2f90-7c41-4d8a-a5e2-6f1d0c9b8e28}"
  description="Model Exchange double integrator that returns chosen FMI statuses and raises events (tests/test_compiled_loop_me.py)"
  generationTool="cartpendulum-cosim tests/me_status_plant" variableNamingConvention="flat">
  <ModelExchange modelIdentifier="MeStatusPlant"/>
  <ModelVariables>
    <Float64 name="time" valueReference="11" causality="independent" variability="continuous"/>
    <Float64 name="d" valueReference="0" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="theta" valueReference="1" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="d_dot" valueReference="2" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="theta_dot" valueReference="3" causality="output" variability="continuous" initial="exact" start="0"/>
    <Float64 name="u" valueReference="4" causality="input" variability="continuous" start="0"/>
    <Float64 name="F_dist" valueReference="5" causality="input" variability="continuous" start="0"/>
    <Float64 name="tau_dist" valueReference="6" causality="input" variability="continuous" start="0"/>
    <Float64 name="der(d)" valueReference="7" causality="local" variability="continuous" derivative="0"/>
    <Float64 name="der(d_dot)" valueReference="8" causality="local" variability="continuous" derivative="2"/>
    <Int32 name="mode" valueReference="10" causality="parameter" variability="fixed" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0" dependencies=""/>
    <Output valueReference="1" dependencies=""/>
    <Output valueReference="2" dependencies=""/>
    <Output valueReference="3" dependencies=""/>
    <ContinuousStateDerivative valueReference="7" dependencies="2"/>
    <ContinuousStateDerivative valueReference="8" dependencies="4"/>
  </ModelStructure>
</fmiModelDescription>
