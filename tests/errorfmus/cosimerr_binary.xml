<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CosimErrBinary" guid="{c0517e44-0000-4000-8000-c05e44000027}"
                     description="y = time, tol = the tolerance fmi2SetupExperiment received (-1: none); test FMU for loading and tolerances"
                     generationTool="tests/errorfmus/cosimerr_builder.py" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="CosimErrBinary" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1" tolerance="1e-5"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="tol" valueReference="1" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
