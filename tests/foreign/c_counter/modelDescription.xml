<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CCounter" guid="{5d0c2f7e-8a41-4d3b-9b6e-c0c0c0c00003}"
  description="Test FMU in C: an Integer step counter, no Real variables" generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="c_counter" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false">
    <SourceFiles><File name="c_counter.c"/></SourceFiles>
  </CoSimulation>
  <LogCategories>
    <Category name="logStatusError" description="Errors, with their reason"/>
    <Category name="logStatusDiscard" description="Discarded calls"/>
  </LogCategories>
  <ModelVariables>
    <ScalarVariable name="count" valueReference="0" causality="output" variability="discrete" initial="exact" description="Number of doSteps times increment"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="increment" valueReference="1" causality="parameter" variability="fixed" description="Added to count on every doStep"><Integer start="1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
