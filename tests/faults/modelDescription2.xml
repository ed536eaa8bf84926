<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="FaultyPlant"
  guid="{8c3f2a5e-6d41-4b7a-9e2f-faa17f0c0de2}"
  description="Test plant that misbehaves on purpose (tests/faults): d_ddot = u + F_dist, theta_ddot = -theta - u + tau_dist, then the fault mode of resources/fault.txt at fault_time"
  generationTool="tests/faults/build.py"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="FaultyPlant"
    canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false"/>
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
    <!-- 1 --><ScalarVariable name="d" valueReference="0" causality="output" variability="continuous" initial="exact" description="cart position"><Real unit="m" start="0.0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="theta" valueReference="1" causality="output" variability="continuous" initial="exact" description="angle"><Real unit="rad" start="0.0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="d_dot" valueReference="2" causality="output" variability="continuous" initial="exact" description="cart velocity"><Real unit="m/s" start="0.0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="theta_dot" valueReference="3" causality="output" variability="continuous" initial="exact" description="angular velocity"><Real unit="rad/s" start="0.0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="u" valueReference="4" causality="input" variability="continuous" description="actuator force"><Real unit="N" start="0.0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="F_dist" valueReference="5" causality="input" variability="continuous" description="disturbance force on the cart"><Real unit="N" start="0.0"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="tau_dist" valueReference="6" causality="input" variability="continuous" description="disturbance torque on the angle"><Real unit="N.m" start="0.0"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="fault_time" valueReference="20" causality="parameter" variability="fixed" initial="exact" description="simulated time of the fault; negative = as resources/fault.txt says"><Real unit="s" start="-1.0"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="slow_ms" valueReference="21" causality="parameter" variability="fixed" initial="exact" description="mode slow: wall-clock sleep per doStep from fault_time on; negative = as resources/fault.txt says"><Real unit="ms" start="-1.0"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="fault_mode" valueReference="22" causality="parameter" variability="fixed" initial="exact" description="-1 as resources/fault.txt says, 0 none, 1 crash, 2 abort, 3 hang, 4 nan, 5 warning, 6 discard, 7 error, 8 fatal, 9 crash_in_free, 10 hang_in_instantiate (no effect once instantiated), 11 slow"><Integer start="-1" min="-1" max="11"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
      <Unknown index="2"/>
      <Unknown index="3"/>
      <Unknown index="4"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
