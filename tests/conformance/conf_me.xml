<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CosimConfMe" guid="{c0f0c5c5-0000-4000-8000-c0f0c5000002}"
                     description="Model-exchange behaviours of exported FMUs: Van der Pol with a time event, a discrete input and a terminate request (tests/conformance/conf_me.c)"
                     generationTool="tests/conformance/build.py" variableNamingConvention="structured"
                     numberOfEventIndicators="0">
  <ModelExchange modelIdentifier="CosimConfMe"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="mu" valueReference="0" causality="parameter" variability="fixed"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="x1_0" valueReference="1" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
    <ScalarVariable name="x2_0" valueReference="2" causality="parameter" variability="fixed"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="t_event" valueReference="3" causality="parameter" variability="fixed"><Real start="-1"/></ScalarVariable>
    <ScalarVariable name="t_terminate" valueReference="4" causality="parameter" variability="fixed"><Real start="-1"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="5" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="ud" valueReference="6" causality="input" variability="discrete"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x1" valueReference="7" causality="local" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="der(x1)" valueReference="8" causality="local" variability="continuous" initial="calculated"><Real derivative="8"/></ScalarVariable>
    <ScalarVariable name="x2" valueReference="9" causality="local" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="der(x2)" valueReference="10" causality="local" variability="continuous" initial="calculated"><Real derivative="10"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="11" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="yd" valueReference="12" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="y2" valueReference="13" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="events" valueReference="0" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="12" dependencies="8"/>
      <Unknown index="13" dependencies="7"/>
      <Unknown index="14" dependencies="10"/>
      <Unknown index="15" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="9" dependencies="10"/>
      <Unknown index="11" dependencies="6 8 10"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
