<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="3.0"
  modelName="FaultyPlant"
  instantiationToken="{8c3f2a5e-6d41-4b7a-9e2f-faa17f0c0de3}"
  description="Test plant that misbehaves on purpose (tests/faults): d_ddot = u + F_dist, theta_ddot = -theta - u + tau_dist, then the fault mode of resources/fault.txt at fault_time"
  generationTool="tests/faults/build.py"
  variableNamingConvention="flat">
  <CoSimulation
    modelIdentifier="FaultyPlant"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="false"
    canSerializeFMUState="false"
    providesDirectionalDerivatives="false"
    hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="ms"><BaseUnit s="1" factor="0.001"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="instantiation and initialisation"/>
    <Category name="logStatusWarning" description="warnings"/>
    <Category name="logStatusDiscard" description="discarded steps"/>
    <Category name="logStatusError" description="errors, and the announcement of a crash, abort or hang"/>
    <Category name="logStatusFatal" description="fatal errors, and any call made after one"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="2.0" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="100" causality="independent" variability="continuous" unit="s" description="simulation time"/>
    <Float64 name="d" valueReference="0" causality="output" variability="continuous" initial="exact" start="0.0" unit="m" description="cart position"/>
    <Float64 name="theta" valueReference="1" causality="output" variability="continuous" initial="exact" start="0.0" unit="rad" description="angle"/>
    <Float64 name="d_dot" valueReference="2" causality="output" variability="continuous" initial="exact" start="0.0" unit="m/s" description="cart velocity"/>
    <Float64 name="theta_dot" valueReference="3" causality="output" variability="continuous" initial="exact" start="0.0" unit="rad/s" description="angular velocity"/>
    <Float64 name="u" valueReference="4" causality="input" variability="continuous" start="0.0" unit="N" description="actuator force"/>
    <Float64 name="F_dist" valueReference="5" causality="input" variability="continuous" start="0.0" unit="N" description="disturbance force on the cart"/>
    <Float64 name="tau_dist" valueReference="6" causality="input" variability="continuous" start="0.0" unit="N.m" description="disturbance torque on the angle"/>
    <Float64 name="fault_time" valueReference="20" causality="parameter" variability="fixed" start="-1.0" unit="s" description="simulated time of the fault; negative = as resources/fault.txt says"/>
    <Float64 name="slow_ms" valueReference="21" causality="parameter" variability="fixed" start="-1.0" unit="ms" description="mode slow: wall-clock sleep per doStep from fault_time on; negative = as resources/fault.txt says"/>
    <Int32 name="fault_mode" valueReference="22" causality="parameter" variability="fixed" start="-1" min="-1" max="11" description="-1 as resources/fault.txt says, 0 none, 1 crash, 2 abort, 3 hang, 4 nan, 5 warning, 6 discard, 7 error, 8 fatal, 9 crash_in_free, 10 hang_in_instantiate (no effect once instantiated), 11 slow"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="0"/>
    <Output valueReference="1"/>
    <Output valueReference="2"/>
    <Output valueReference="3"/>
  </ModelStructure>
</fmiModelDescription>
