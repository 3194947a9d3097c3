<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CosimErrInputs" guid="{c0517e44-0000-4000-8000-c05e44000010}"
                     description="inputs of four kinds copied to outputs, and the integral of u (test FMU)"
                     generationTool="tests/errorfmus/cosimerr_builder.py" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="CosimErrInputs" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="ud" valueReference="1" causality="input" variability="discrete"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="b" valueReference="0" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="y_u" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="y_ud" valueReference="3" causality="output" variability="discrete" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="x" valueReference="4" causality="output" variability="continuous" initial="calculated"><Real/></ScalarVariable>
    <ScalarVariable name="y_n" valueReference="1" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="y_b" valueReference="1" causality="output" variability="discrete" initial="calculated"><Boolean/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="1"/>
      <Unknown index="6" dependencies="2"/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies="3"/>
      <Unknown index="9" dependencies="4"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5" dependencies="1"/>
      <Unknown index="6" dependencies="2"/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies="3"/>
      <Unknown index="9" dependencies="4"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
