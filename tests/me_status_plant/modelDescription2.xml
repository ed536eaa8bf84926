<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="MeStatusPlant" guid="{3b6e2f90-7c41-4d8a-a5e2-6f1d0c9b8e27}"
  description="Model Exchange double integrator that returns chosen FMI statuses and raises events (tests/test_compiled_loop_me.py)"
  generationTool="cartpendulum-cosim tests/me_status_plant" variableNamingConvention="flat" numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="MeStatusPlant"/>
  <ModelVariables>
    <ScalarVariable name="d" valueReference="0" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="theta" valueReference="1" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="d_dot" valueReference="2" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="theta_dot" valueReference="3" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="4" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="F_dist" valueReference="5" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="tau_dist" valueReference="6" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="der(d)" valueReference="7" causality="local" variability="continuous"><Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="der(d_dot)" valueReference="8" causality="local" variability="continuous"><Real derivative="3"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="10" causality="parameter" variability="fixed"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
    </Derivatives>
  </ModelStructure>
</fmiModelDescription>
